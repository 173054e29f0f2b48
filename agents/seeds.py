"""Seeds: the evaluation block, the training range, and the checks that keep the two apart (stdlib only).

:data:`EVAL_SEEDS` is the block 10 000..10 999; :data:`TRAIN_SEED_RANGE` (0..9 999) is where training seeds
must come from (:func:`check_train_seed`), so no evaluation episode was ever seen in training. SB3's
``make_vec_env(seed=s, n_envs=n)`` uses the seeds s..s+n-1; pass ``n_envs`` to the check. The conventions are
in docs/conventions.md#seeds.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

#: First evaluation seed; the evaluation block is EVAL_SEED_START .. EVAL_SEED_START + 999.
EVAL_SEED_START = 10_000
#: The evaluation seeds, in the order they are used (``seeds=n`` takes the first n).
EVAL_SEEDS: tuple[int, ...] = tuple(range(EVAL_SEED_START, EVAL_SEED_START + 1000))
#: Seeds training code may use (environment resets and vec-env seeds); disjoint from :data:`EVAL_SEEDS`.
TRAIN_SEED_RANGE = range(0, EVAL_SEED_START)


def eval_seeds(n: int | None = None, offset: int = 0) -> list[int]:
    """The first ``n`` evaluation seeds after ``offset`` (all 1000 when ``n`` is None)."""
    if offset < 0 or (n is not None and n < 1):
        raise ValueError(f"need n >= 1 and offset >= 0, got n={n}, offset={offset}")
    stop = len(EVAL_SEEDS) if n is None else offset + n
    if stop > len(EVAL_SEEDS):
        raise ValueError(f"only {len(EVAL_SEEDS)} evaluation seeds exist; asked for {n} after offset {offset}")
    return list(EVAL_SEEDS[offset:stop])


def check_train_seed(seed: int, n_envs: int = 1) -> int:
    """Raise ``ValueError`` unless the seeds ``seed .. seed + n_envs - 1`` all lie in :data:`TRAIN_SEED_RANGE`.

    Training code calls this on its ``--seed`` so that no training episode shares a seed with the evaluation.

    Returns:
        ``seed``, for chaining.
    """
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"a training seed must be an integer, got {seed!r}")
    last = seed + n_envs - 1
    if seed not in TRAIN_SEED_RANGE or last not in TRAIN_SEED_RANGE:
        raise ValueError(f"training seeds {seed}..{last} must lie in {TRAIN_SEED_RANGE.start}.."
                         f"{TRAIN_SEED_RANGE.stop - 1}; {EVAL_SEED_START}.. is reserved for evaluation")
    return seed


def resolve_seeds(seeds: int | Sequence[int] | None, allow_train_seeds: bool = False) -> list[int]:
    """An explicit seed list from a count (the first n of :data:`EVAL_SEEDS`) or a list (validated)."""
    if seeds is None:
        return eval_seeds(10)
    if isinstance(seeds, bool) or isinstance(seeds, (str, bytes)):
        raise TypeError(f"seeds must be a count or a list of integer seeds, got {seeds!r}")
    if isinstance(seeds, numbers.Integral):  # also numpy integers, which register as Integral
        return eval_seeds(int(seeds))
    if not isinstance(seeds, Sequence) and not hasattr(seeds, "__iter__"):
        raise TypeError(f"seeds must be a count or a list of integer seeds, got {seeds!r}")
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral):
            raise TypeError(f"seeds must be integers, got {s!r} in {list(seeds)!r}")
        out.append(int(s))
    if not out:
        raise ValueError("the seed list is empty")
    if len(set(out)) != len(out):
        raise ValueError(f"the seed list has duplicates: {out}")
    bad = [s for s in out if s in TRAIN_SEED_RANGE]
    if bad and not allow_train_seeds:
        train = f"{TRAIN_SEED_RANGE.start}..{TRAIN_SEED_RANGE.stop - 1}"
        raise ValueError(f"seeds {bad} lie in the training range {train}; "
                         f"evaluate on EVAL_SEEDS {EVAL_SEEDS[0]}..{EVAL_SEEDS[-1]} (or pass allow_train_seeds=True)")
    return out


#: What :func:`parse_seed_list` accepts, as its error message says it.
SEED_LIST_FORMS = "a range A-B, a list A,B,C or both (0-99,120) of seeds"
#: What :func:`parse_seed_spec` accepts (a count as well).
SEED_SPEC_FORMS = "a count N, a range A-B or a list A,B,C of seeds (or both: 0-99,120)"


def parse_seed_list(text: str, forms: str = SEED_LIST_FORMS) -> list[int]:
    """The seeds of ``"A-B"`` (inclusive), ``"a,b,c"`` or a mix of both (``"0-499,535,592-593"``), in order.

    A bare number is one seed. This is also how seed lists are written into files (tuned gains' provenance,
    :func:`agents.tune.format_seeds`), so anything written can be read back.

    Args:
        text: The list.
        forms: What the caller accepts, for the message of a malformed list (``"expected <forms>, got ..."``).

    Raises:
        ValueError: Not of this form (the message names ``forms``), a negative seed, a reversed range or a
            repeated seed.
    """
    t = str(text).strip()
    out: list[int] = []
    try:
        for part in t.split(","):
            part = part.strip()
            if "-" in part.lstrip("-"):
                lo_txt, _, hi_txt = part.rpartition("-") if part.startswith("-") else part.partition("-")
                lo, hi = int(lo_txt), int(hi_txt)
                if hi < lo:
                    raise ValueError(f"reversed seed range {part!r}: write it low-high, e.g. {hi}-{lo}")
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError as exc:
        if "seed" in str(exc):
            raise
        raise ValueError(f"expected {forms}, got {text!r}") from None
    if any(s < 0 for s in out):
        raise ValueError(f"seeds must be >= 0, got {text!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"the seed list {text!r} repeats a seed")
    return out


def parse_seed_spec(text: str) -> int | list[int]:
    """The seeds of a command-line ``--seeds`` value: a count ``N``, or a list as :func:`parse_seed_list` reads it.

    A count means "the first N seeds of the command's range" and is returned as an int; a range or a list
    (``A-B``, ``A,B,C``, or both: ``0-99,120``) is returned as the explicit list (the caller checks it against
    :data:`EVAL_SEEDS` or :data:`TRAIN_SEED_RANGE`).

    Raises:
        ValueError: Not of these forms, a count < 1, a negative seed, a reversed range or a repeated seed.
    """
    t = text.strip()
    if "," in t or "-" in t.lstrip("-"):
        return parse_seed_list(t, SEED_SPEC_FORMS)
    try:
        n = int(t)
    except ValueError:
        raise ValueError(f"expected {SEED_SPEC_FORMS}, got {text!r}") from None
    if n < 1:
        raise ValueError(f"a seed count must be >= 1, got {n}")
    return n
