"""Errors that ampkit raises for bad user input."""


class MotionDataError(ValueError):
    """A motion or character file is missing or malformed; the message names the file, the frame and the field."""


class ConfigError(ValueError):
    """A configuration value is out of range; the message names the field and the fix."""


def require(cond: bool, name: str, fix: str) -> None:
    """Raise ``ConfigError("{name}: {fix}")`` unless ``cond``: the check of every config's ``__post_init__``."""
    if not cond:
        raise ConfigError(f"{name}: {fix}")
