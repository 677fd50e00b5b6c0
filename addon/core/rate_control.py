"""Rate control of the sequence codec: the vertex step, handle share and step schedule that
reach a ``psnr`` target in the fewest bytes, or the best ``psnr`` within a ``bpvf`` rate.

Every try is a whole :meth:`sequence_codec.SequenceEncoder.encode` of the sequence, so the
search spends few of them: a bracket, then false position on the log step.
"""

import numpy as np

from .metrics import bbox_diagonal, sequence_errors
from .sequence_codec import STEP_SCHEDULES, WAVELET_RATIOS, step_for_psnr
from .threads import one_blas_thread

HANDLE_FRACTIONS = (0.01, 0.02, 0.04, 0.08)  # what rate control tries: finer steps pay for more handles


class TargetOutOfReach(ValueError):
    """No vertex step reaches the rate control's target."""


@one_blas_thread
def encode_for_target(encoder, frames, psnr=None, bpvf=None, iterations=10, handle_fractions=HANDLE_FRACTIONS,
                      step_schedules=STEP_SCHEDULES, **options):
    """Search the vertex step for a target ``psnr`` (the smallest stream among the tries
    reaching it) or ``bpvf`` (the highest psnr among those within it). Returns the EncodedSequence.

    After bracketing the target within a factor of 4, the bracket shrinks by false position on
    the log step (Illinois variant: psnr and rate are nearly affine in it; a bisection after a
    try that did not halve it), for at most ``iterations`` tries, stopping early where that many
    bisections would (a 4^(2^-iterations) bracket) or when the good end is within 0.01 dB or
    0.1 % of the target: 6-11 tries in all on the bench's sequences instead of 12-14, the
    results within ±0.5 % of the bisection's bytes (psnr and rate are not quite monotone in
    the step, so neither search finds the best step exactly).

    In inter mode the search runs for each share of ``handle_fractions`` in turn (ascending,
    see :func:`sequence_handles.handle_ladder`) while the result improves (fewer bytes at a psnr target, a
    higher psnr within a rate), each from the step the previous one
    found and within a factor of 1.5 of it (5-10 more tries). Streams are compared at the target,
    not at one step: at a given step more handles also raise the psnr (cactus at 1.3e-4:
    84.1 dB with 1 %, 86.8 dB with 8 %). Then, at the share kept, each of ``step_schedules``
    after the first, every one from the step that share's search found, and the best is kept
    (elastic cow at Draco 8-bit's psnr: (16, 10, 6) lost from the step (16, 8, 8) found, 30,981
    bytes, and won from its own start, 30,716).
    """
    frames = np.asarray(frames, dtype=np.float64)
    T, n = frames.shape[:2]
    report = options.pop("progress", None)
    inter = options.get("mode", "inter") == "inter"
    fractions = tuple(handle_fractions) if inter else (0.0,)
    schedules = tuple(step_schedules) if inter else tuple(step_schedules)[:1]
    expected_tries = iterations + 3 + 6 * (len(fractions) + len(schedules) - 2)
    attempts = []
    plain_below = {}  # (handle share, schedule) → the coarsest step whose stream was smaller without image layers

    def attempt(step, fraction, schedule):
        """``(encoded, margin)``: how far the result is on the good side of the target (≥ 0: reached)."""
        attempts.append(step)
        if report is not None:
            options["progress"] = lambda done, message: report(
                min((len(attempts) - 1 + done) / expected_tries, 0.99),
                f"rate control, try {len(attempts)} (step {step:.3g}, {100 * fraction:g} % handles"
                f"{'' if schedule == STEP_SCHEDULES[0] else ', steps ' + ' / '.join(map(str, schedule)) + ' eighths'}"
                f"): {message}")
        # Image layers pay less the finer the step: below a step whose stream was smaller
        # without them, code without them at once rather than both ways.
        plain = step <= plain_below.get((fraction, schedule), 0.0) and options.get("image_ratios", WAVELET_RATIOS)
        encoded = encoder.encode(frames, step, handle_fraction=fraction, schedule=schedule,
                                 **dict(options, image_ratios=()) if plain else options)
        if encoded.dropped_images:
            plain_below[fraction, schedule] = max(step, plain_below.get((fraction, schedule), 0.0))
        if psnr is not None:
            return encoded, sequence_errors(frames, encoded.decoded)["psnr"] - psnr
        return encoded, (bpvf - 8.0 * len(encoded.data) / (T * n)) / bpvf

    def better(a, b):
        """At a psnr target fewer bytes win; within a rate, the higher psnr."""
        if psnr is not None:
            return len(a.data) < len(b.data)
        return sequence_errors(frames, a.decoded)["psnr"] > sequence_errors(frames, b.decoded)["psnr"]

    start = step_for_psnr(bbox_diagonal(frames[0]), psnr if psnr is not None else 60.0)
    chosen = {"fraction": fractions[0], "schedule": schedules[0]}
    try:
        best, step = _search_step(lambda s: attempt(s, **chosen), start, 4.0, iterations, psnr is not None, better)
    except TargetOutOfReach:
        what = f"{psnr} dB" if psnr is not None else f"{bpvf} bpvf"
        raise TargetOutOfReach(f"{what} is out of reach for this sequence") from None

    def climb(setting, values, ladder):
        """Try ``values`` of one setting in turn and keep the best: on a ``ladder``, each from the
        step the last kept one found, while they win; otherwise each from the step the setting
        started at (the searches land apart by rate control's scatter, so a value that lost from
        another value's step may still win from its own)."""
        nonlocal best, step
        start = step
        for value in values:
            trial_setting = dict(chosen, **{setting: value})
            try:
                trial, trial_step = _search_step(lambda s: attempt(s, **trial_setting), step if ladder else start,
                                                 1.5, iterations, psnr is not None, better)
            except TargetOutOfReach:
                if ladder:
                    return
                continue
            if better(trial, best):
                best, step = trial, trial_step
                chosen[setting] = value
            elif ladder:
                return

    climb("fraction", fractions[1:], ladder=True)
    climb("schedule", schedules[1:], ladder=False)
    return best


def _search_step(attempt, good, factor, iterations, on_psnr, better):
    """The step search of :func:`encode_for_target` from ``good``, bracketing within ``factor``;
    returns the stream that ``better`` prefers among the tries that reach the target (psnr and
    rate are not quite monotone in the step, so the last such try is not always it) and the step
    the search ended at, which later searches start from."""
    toward_good = 1 / factor if on_psnr else factor  # finer steps raise psnr; coarser ones cut the rate
    best = None

    def reached(encoded):
        nonlocal best
        if best is None or not better(best, encoded):  # ties: the later try, nearer the target
            best = encoded

    for _ in range(8):
        encoded, good_margin = attempt(good)
        if good_margin >= 0:
            reached(encoded)
            break
        good *= toward_good
    else:
        raise TargetOutOfReach("no step within 8 brackets reaches the target")
    bad = good / toward_good
    for _ in range(8):
        encoded, bad_margin = attempt(bad)
        if bad_margin < 0:
            break
        reached(encoded)
        good, good_margin, bad = bad, bad_margin, bad / toward_good
    close_enough = 0.01 if on_psnr else 0.001
    resolution = np.log(4.0) / 2 ** iterations
    kept, bisect = None, False  # the end the last try kept (Illinois halving); a bisection next
    g, b = np.log(good), np.log(bad)
    weight_good, weight_bad = good_margin, bad_margin
    for _ in range(iterations):
        width = abs(b - g)
        if width <= resolution or good_margin <= close_enough:
            break
        share = 0.5 if bisect else min(max(weight_good / (weight_good - weight_bad), 0.05), 0.95)
        middle = g + share * (b - g)  # where the line through the ends crosses the target
        encoded, margin = attempt(float(np.exp(middle)))
        if margin >= 0:
            reached(encoded)
            g, good_margin, weight_good = middle, margin, margin
            weight_bad = weight_bad / 2 if kept == "bad" else weight_bad
            kept = "bad"
        else:
            b, weight_bad = middle, margin
            weight_good = weight_good / 2 if kept == "good" else weight_good
            kept = "good"
        bisect = abs(b - g) > 0.5 * width  # a try that did not halve the bracket: bisect next
    return best, float(np.exp(g))
