"""Errors that ampkit raises for bad user input, and for training that diverges."""


class MotionDataError(ValueError):
    """A motion or character file is missing or malformed; the message names the file, the frame and the field."""


class ConfigError(ValueError):
    """A configuration value is out of range; the message names the field and the fix."""


class NonFiniteError(ArithmeticError):
    """Training produced NaN or inf that it cannot repair; the message says where, and what to do."""


def require(cond: bool, name: str, fix: str) -> None:
    """Raise ``ConfigError("{name}: {fix}")`` unless ``cond``: the check of every config's ``__post_init__``."""
    if not cond:
        raise ConfigError(f"{name}: {fix}")
