"""Progress callbacks of the steps of a longer job."""


def scaled(progress, lo, hi):
    """``progress`` for a step that spans ``lo`` .. ``hi`` of the whole (None stays None)."""
    if progress is None:
        return None
    return lambda fraction, message=None: progress(lo + (hi - lo) * fraction, message)


def together(progress, weights, message):
    """Callbacks of steps running at the same time (threads), drawn as one:
    step i's fraction counts ``weights[i]`` of the whole (Nones stay None)."""
    if progress is None:
        return [None] * len(weights)
    import threading

    lock = threading.Lock()
    fractions = [0.0] * len(weights)
    total = float(sum(weights)) or 1.0

    def step(i):
        def report(fraction, _message=None):
            with lock:
                fractions[i] = fraction
                progress(sum(w * f for w, f in zip(weights, fractions)) / total, message)
        return report

    return [step(i) for i in range(len(weights))]


def rows(progress, total, message):
    """``advance(n)``: n more of `total` rows done, reported as a fraction
    (from any thread); None for no progress."""
    if progress is None:
        return None
    import threading

    lock = threading.Lock()
    done = [0]

    def advance(n):
        with lock:
            done[0] += n
            progress(done[0] / max(total, 1), message)

    return advance
