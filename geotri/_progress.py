"""Progress callbacks of the steps of a longer job."""


def scaled(progress, lo, hi):
    """``progress`` for a step that spans ``lo`` .. ``hi`` of the whole (None stays None)."""
    if progress is None:
        return None
    return lambda fraction, message=None: progress(lo + (hi - lo) * fraction, message)
