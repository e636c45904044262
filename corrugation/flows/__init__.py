"""Prefect flows: the nightly run, backfills and the served deployments.

Import :mod:`corrugation.flows.nightly` only after :func:`prefect_environment` (the
CLI does it): Prefect reads its settings when it is first imported.
"""

import os
import pathlib


def prefect_environment(home):
    """Point Prefect at the data home and keep it offline, unless already set.

    ``PREFECT_HOME`` defaults to ``HOME/prefect`` (its database of flow runs and
    the temporary server's files) and analytics are off, so the nightly run needs
    no network and leaves nothing in the user's own Prefect profile. A
    ``PREFECT_API_URL`` set by the user (a standalone server, docs/OPERATIONS.md)
    is kept.
    """
    os.environ.setdefault("PREFECT_HOME", str(pathlib.Path(home) / "prefect"))
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
