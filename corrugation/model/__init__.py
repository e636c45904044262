"""The mechanical corrugation simulator (no I/O, no Prefect).

The paper's spring-mass model (Zheng et al., eqs. 1-8): an oscillator over a
deformable, periodic sand surface, with wave-number counting, sweeps and the
power-law fit of eq. (8).
"""
