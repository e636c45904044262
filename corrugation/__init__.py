"""corrugation: when and where washboard corrugation forms on snowy and icy roads."""

__version__ = "0.1.0"
