"""The one error type for user mistakes."""


class SurereachError(ValueError):
    """A value the user gave is wrong; the message names it and says how to fix it."""


class FileExists(SurereachError):
    """A file the user asked not to replace exists already."""
