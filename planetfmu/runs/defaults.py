"""Default run length and sample rate, apart from the runners so the command line reads them cheaply."""

__all__ = ["DEFAULT_REVOLUTIONS", "DEFAULT_SAMPLE_RATE"]

DEFAULT_REVOLUTIONS = 16.0  # carrier revolutions of a record (1.488 s for Table 1)
DEFAULT_SAMPLE_RATE = 50e3  # Hz, the paper's
