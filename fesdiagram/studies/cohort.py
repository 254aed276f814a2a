"""A virtual cohort: N participant files drawn from the documented population, each checked as
the default participants are (``fesdiagram cohort N --seed S --out DIR``).

Participant ``i`` (``V001``, ``V002``, ...) is drawn from its own random stream,
``SeedSequence(seed, spawn_key=(i,))``: its file depends only on the seed and ``i``, so the same
N and seed give the same files byte for byte, in any number of processes, and a cohort of 10 is
the first 10 files of the cohort of 100 of the same seed. A draw is accepted when it passes, in
this order (cheapest first):

1. the participant's own ranges (``Participant.validate``: every field, the threshold below
   the identification's step, MX1 above MTC, evoked below voluntary torque);
2. the simulated identification (``systems/plant/identification.py``, the paper's 50 us ladder
   on the walker's own muscle): it must find every channel's ``u_thr`` and ``u_max`` as drawn,
   as it does for P01-P06;
3. the protocol's validation (``protocol.validate_files``): every protocol scenario loaded and
   validated with this participant, the swing fitted at each speed and slope and its targets
   reached (the check that refuses a participant file before ``fesdiagram protocol`` runs).

A draw that fails is drawn again from the same stream (the next draws); every redraw is counted
with its reason and kept in ``cohort.yaml``, never dropped silently. Validation runs in the
process pool of the protocol (``fesdiagram/runs/pool.py``), one task per participant; the swing
fits it makes are stored on disk (``swing_fit_store``), so the cohort's protocol starts at once.
"""

from __future__ import annotations

import math
import os
import re
import statistics
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram import __version__
from fesdiagram.errors import UserInputError
from fesdiagram.runs.pool import drain, worker_pool
from fesdiagram.scenario.participants import COHORT_SUMMARY, dump_participant
from fesdiagram.scenario.schema import PROTOCOL_DIR, protocol_files
from fesdiagram.studies.population import (
    GENERATOR_VERSION,
    POPULATION,
    Population,
    documented,
    draw_values,
    to_participant,
)
from systems.channels import CHANNELS

MAX_PARTICIPANTS = 10_000
MAX_SEED = 2**32 - 1
MAX_DRAWS = 100
"""Draws of one participant before the cohort gives up (the population or the validation set
is then wrong: no person of it passes)."""
REFERENCE_DRAWS = 10_000
"""Unvalidated draws of the population that ``cohort.yaml`` compares the cohort with."""
REFERENCE_SEED = 20_240_527


@dataclass(frozen=True)
class Redraw:
    """One rejected draw: the check that refused it (``reason``) and its message."""

    reason: str
    message: str


@dataclass(frozen=True)
class Drawn:
    """One accepted participant: its file's text, its drawn values, the draws it rejected."""

    index: int
    name: str
    text: str
    values: dict[str, Any]
    redraws: tuple[Redraw, ...] = ()
    error: str = ""
    """Set (and ``text`` empty) when no draw of :data:`MAX_DRAWS` passed."""

    @property
    def label(self) -> str:
        return self.name

    @property
    def status(self) -> str:
        """For the progress bar: ``failed``, or ``done`` with the redraws it took."""
        if self.error:
            return "failed"
        return f"done, {len(self.redraws)} redrawn" if self.redraws else "done"


@dataclass(frozen=True)
class CohortResult:
    """What :func:`make_cohort` wrote."""

    folder: Path
    files: list[Path]
    participants: list[Drawn]
    wall_s: float
    summary: Path = field(default_factory=Path)

    @property
    def redraws(self) -> list[Redraw]:
        return [r for p in self.participants for r in p.redraws]

    def redraws_by_reason(self) -> dict[str, int]:
        return by_reason(self.redraws)


def by_reason(redraws: Sequence[Redraw]) -> dict[str, int]:
    """How many redraws each reason caused, most frequent first."""
    return dict(Counter(r.reason for r in redraws).most_common())


def participant_name(index: int, n: int) -> str:
    """``V001`` .. (at least three digits, as many as ``n`` needs)."""
    return f"V{index + 1:0{max(3, len(str(n)))}d}"


def check_arguments(n: Any, seed: Any, out: Path, jobs: Any) -> None:
    """``UserInputError`` naming the argument and its range for a bad N, seed, folder or job
    count."""
    if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_PARTICIPANTS):
        raise UserInputError(f"N: got {n!r}, must be an integer in [1, {MAX_PARTICIPANTS}]")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= MAX_SEED):
        raise UserInputError(f"--seed: got {seed!r}, must be an integer in [0, {MAX_SEED}]")
    if jobs is not None and not (isinstance(jobs, int) and jobs >= 1):
        raise UserInputError(f"--jobs: got {jobs!r}, must be an integer >= 1")
    if out.exists() and not out.is_dir():
        raise UserInputError(f"--out: got {str(out)!r}, a file; must be a folder (new or empty)")
    if out.is_dir() and any(out.iterdir()):
        raise UserInputError(
            f"--out: folder {str(out)!r} is not empty; must be a new or empty folder (a cohort "
            "is never written over another: delete it or choose another folder)"
        )


def participant_stream(seed: int, index: int) -> np.random.Generator:
    """The random stream of participant ``index`` of the cohort of ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def _header(name: str, seed: int, index: int, draw: int, files: Sequence[Path]) -> str:
    """The file's comment lines: where it came from, how to make it again, what it passed."""
    against = ("the 18 recordings of scenarios/protocol/" if _is_protocol(files)
               else "the scenarios " + ", ".join(Path(f).stem for f in files))
    return (
        f"# Virtual participant {name}: participant {index + 1} of the cohort of seed {seed},\n"
        f"# accepted on draw {draw} of its stream (cohort generator {GENERATOR_VERSION}, "
        f"fesdiagram {__version__}).\n"
        f"# Made by `fesdiagram cohort N --seed {seed} --out DIR` (any N > {index}: the file "
        "is the same);\n"
        "# drawn from the population of docs/plant.md (\"A virtual cohort\"), checked like "
        "P01-P06:\n"
        "# its ranges, the simulated identification finds its u_thr/u_max, and it validates "
        f"for\n# {against}.\n"
    )


def _is_protocol(files: Sequence[Path]) -> bool:
    return [Path(f).resolve() for f in files] == [f.resolve() for f in protocol_files()]


def _field_of(message: str) -> str:
    """The participant field a validation message names (``target_mtc_m``), else its start."""
    found = re.search(r"participant field ([\w.]+):", message) or re.search(
        r"field '([\w.]+)'", message)
    return found.group(1) if found else message.split(":")[0][:60]


def _identification_error(person: Any) -> str:
    """'' when the simulated identification finds every channel's u_thr/u_max as drawn, else
    what it found instead."""
    from systems.plant.identification import identify_participant

    found = identify_participant(person)
    for channel in CHANNELS:
        muscle, got = person.muscle(channel), found[channel]
        if (got.u_thr_us, got.u_max_us) == (muscle.u_thr_us, muscle.u_max_us):
            continue
        why = {"saturation": "the torque's last rise before the drawn u_max_us is under 5 %",
               "limit": "the ladder's limit reached unsaturated",
               "no response": "no measurable torque"}.get(got.limited_by, got.limited_by)
        return (f"{channel}: drawn u_thr_us/u_max_us {muscle.u_thr_us:g}/{muscle.u_max_us:g} "
                f"us, the identification finds {got.u_thr_us or 0:g}/{got.u_max_us or 0:g} us "
                f"({why})")
    return ""


def _scenario_condition(file: Path) -> str:
    from fesdiagram.yaml_reading import parse_yaml

    try:
        raw = parse_yaml(Path(file).read_text(), what=str(file))
        return f"{float(raw['speed_m_s']):g} m/s, {float(raw.get('slope_deg', 0.0)):+g} deg"
    except (OSError, KeyError, TypeError, ValueError, UserInputError):
        return Path(file).stem


def draw_participant(
    population: Population, seed: int, index: int, n: int, files: Sequence[Path],
    max_draws: int = MAX_DRAWS,
) -> Drawn:
    """Participant ``index`` of the cohort of ``seed``: its stream's draws until one passes
    (module docstring); never raises for a failed draw (it is a :class:`Redraw`)."""
    from fesdiagram.studies.protocol import validate_files

    name = participant_name(index, n)
    rng = participant_stream(seed, index)
    redraws: list[Redraw] = []
    with tempfile.TemporaryDirectory(prefix="fesdiagram-cohort-") as tmp:
        for draw in range(1, max_draws + 1):
            person_seed = int(rng.integers(1, 2**31))
            values = draw_values(population, rng)
            person = to_participant(values, name, person_seed)
            try:
                person.validate()
            except ValueError as exc:
                redraws.append(Redraw(f"participant: {_field_of(f'participant field {exc}')}",
                                      str(exc)))
                continue
            error = _identification_error(person)
            if error:
                redraws.append(Redraw(f"identification: {error.split(':')[0]}", error))
                continue
            text = _header(name, seed, index, draw, files) + dump_participant(person)
            path = Path(tmp) / f"{name}.yaml"
            path.write_text(text)
            bad, message, _, _ = validate_files(str(path), files, 1.0)
            if bad is not None and message is not None:
                where = _scenario_condition(Path(files[bad]))
                message = message.replace(f"{tmp}{os.sep}", "")
                redraws.append(Redraw(f"protocol: {_field_of(message)} at {where}", message))
                continue
            return Drawn(index, name, text, values, tuple(redraws))
    return Drawn(index, name, "", {}, tuple(redraws),
                 error=f"{name}: none of {max_draws} draws passed; the last: "
                       f"{redraws[-1].message if redraws else '?'}")


def make_cohort(
    n: int,
    seed: int,
    out: str | Path,
    *,
    jobs: int | None = None,
    scenarios: Sequence[Path] | None = None,
    population: Population = POPULATION,
    max_draws: int = MAX_DRAWS,
    progress: bool = True,
) -> CohortResult:
    """Draw, check and write ``n`` participants into ``out`` (``V001.yaml`` ...) and
    ``out/cohort.yaml`` (module docstring). ``scenarios``: the files every participant must
    validate for (default: the protocol's 18). Bad arguments raise :class:`UserInputError`
    (exit code 2) before anything is drawn; a participant none of whose ``max_draws`` draws
    passes raises ``RuntimeError`` and writes nothing."""
    out = Path(out)
    check_arguments(n, seed, out, jobs)
    files = [Path(f) for f in scenarios] if scenarios is not None else protocol_files()
    start = time.perf_counter()
    workers = min(n, jobs if jobs is not None else (os.cpu_count() or 1))  # 1: no pool
    drawn: dict[int, Drawn] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="cohort", unit="participant", file=sys.stderr)
    try:
        if workers == 1:  # in this process: no pool to start
            for i in range(n):
                drawn[i] = draw_participant(population, seed, i, n, files, max_draws)
                if bar is not None:
                    bar.set_postfix_str(f"{drawn[i].name} {drawn[i].status}")
                    bar.update(1)
        else:
            with worker_pool(workers) as pool:
                futures = {pool.submit(draw_participant, population, seed, i, n, files,
                                       max_draws): participant_name(i, n) for i in range(n)}
                for name, result, died in drain(futures, bar):
                    i = int(name[1:]) - 1
                    if result is None:
                        result = Drawn(i, name, "", {}, error=f"{name}: worker died: {died}")
                    drawn[i] = result
    finally:
        if bar is not None:
            bar.close()
    people = [drawn[i] for i in range(n)]
    failed = [p.error for p in people if p.error]
    if failed:
        raise RuntimeError("cohort: " + "; ".join(failed[:3])
                           + (f" (and {len(failed) - 3} more)" if len(failed) > 3 else ""))
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for person in people:
        written.append(_write(out / f"{person.name}.yaml", person.text))
    summary = _write(out / COHORT_SUMMARY, summary_text(people, seed, files, population))
    return CohortResult(out, written, people, time.perf_counter() - start, summary)


def _write(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file (never a torn file)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------------------------
# cohort.yaml: the cohort against the population it was drawn from
# --------------------------------------------------------------------------------------------

BY_SEX = (
    "height_m", "mass_kg", "bmi", "ankle.max_dorsiflexion_torque_nm",
    "ankle.max_plantarflexion_torque_nm", *(f"{c}.max_torque_nm" for c in CHANNELS),
)
"""Quantities whose distribution depends on sex: summarised per sex."""


def _stats(xs: Sequence[float]) -> dict[str, float]:
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return {"n": len(xs), "mean": _num(statistics.fmean(xs)), "sd": _num(sd),
            "min": _num(min(xs)), "max": _num(max(xs))}


def _num(x: float) -> float:
    return float(f"{x:.5g}")


def _corr(values: Sequence[dict[str, Any]], a: str, b: str) -> float:
    if len(values) < 3:
        return math.nan
    return _num(float(np.corrcoef([v[a] for v in values], [v[b] for v in values])[0, 1]))


def describe_values(values: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Summary statistics of drawn values: the fraction of women, the height-mass correlation
    per sex, how often each identified ``u_thr_us`` occurs (all channels), and each quantity's
    n, mean, SD, min and max (per sex for :data:`BY_SEX`)."""
    groups = {s: [v for v in values if v["sex"] == s] for s in ("male", "female")}
    stats: dict[str, Any] = {
        "female_fraction": _num(len(groups["female"]) / len(values)),
        "height_mass_correlation": {s: _corr(g, "height_m", "mass_kg")
                                    for s, g in groups.items() if g},
        "u_thr_us_counts": dict(sorted(Counter(
            int(v[f"{c}.u_thr_us"]) for v in values for c in CHANNELS).items())),
    }
    for key in values[0]:
        if key == "sex":
            continue
        if key in BY_SEX:
            stats[key] = {s: _stats([v[key] for v in g]) for s, g in groups.items() if g}
        else:
            stats[key] = _stats([v[key] for v in values])
    return stats


def compared(cohort: dict[str, Any], population: dict[str, Any],
             words: dict[str, str]) -> dict[str, Any]:
    """Each quantity's cohort statistics next to the population's and its distribution in
    words (:func:`population.documented`; a channel's key by its muscle or field name)."""
    table: dict[str, Any] = {}
    for key, got in cohort.items():
        channel, _, rest = key.partition(".")
        word = words.get(key) or words.get(f"{channel[:2]}.{rest}") or words.get(rest)
        table[key] = {"cohort": got, "population": population.get(key)}
        if word:
            table[key]["distribution"] = word
    return table


_REFERENCE: dict[str, dict[str, Any]] = {}


def reference_statistics(population: Population) -> dict[str, Any]:
    """:func:`describe_values` of :data:`REFERENCE_DRAWS` unvalidated draws of ``population``
    (a fixed stream): the population's own (truncated) distributions, against which
    ``cohort.yaml`` puts the cohort (kept per population in this process: 2-3 s to make)."""
    key = repr(population)
    if key not in _REFERENCE:
        rng = np.random.default_rng(REFERENCE_SEED)
        _REFERENCE[key] = describe_values([draw_values(population, rng)
                                           for _ in range(REFERENCE_DRAWS)])
    return _REFERENCE[key]


def summary_text(people: Sequence[Drawn], seed: int, files: Sequence[Path],
                 population: Population) -> str:
    """``cohort.yaml``: the cohort's seed, versions, the checks, every redraw by reason (with
    the first message of each), and the cohort's statistics next to the population's; nothing
    of where or how fast it ran, so the same N and seed give the same file."""
    import yaml

    redraws = [r for p in people for r in p.redraws]
    first: dict[str, str] = {}
    for r in redraws:
        first.setdefault(r.reason, r.message)
    cohort = describe_values([p.values for p in people])
    reference = reference_statistics(population)
    data = {
        "generator": "fesdiagram cohort",
        "generator_version": GENERATOR_VERSION,
        "fesdiagram_version": __version__,
        "numpy_version": np.__version__,
        "command": f"fesdiagram cohort {len(people)} --seed {seed} --out DIR",
        "n": len(people),
        "seed": seed,
        "participants": [p.name for p in people],
        "checks": ["participant ranges (Participant.validate)",
                   "simulated identification finds u_thr_us/u_max_us as drawn",
                   "validates for " + ("the 18 protocol recordings (scenarios/protocol/)"
                                       if _is_protocol(files) else
                                       ", ".join(_relative(f) for f in files))],
        "draws": len(people) + len(redraws),
        "redraws": len(redraws),
        "redraws_by_reason": by_reason(redraws),
        "redraw_examples": first,
        "redrawn_participants": {p.name: len(p.redraws) for p in people if p.redraws},
        "statistics_note": (
            f"cohort: the {len(people)} accepted participants; population: {REFERENCE_DRAWS} "
            "unvalidated draws of the documented distributions, truncated to their ranges "
            "(docs/plant.md, 'A virtual cohort', has each one's source); a redraw that depends "
            "on a quantity shows as a difference between the two"),
        "statistics": compared(cohort, reference, documented(population)),
    }
    head = (f"# Virtual cohort of {len(people)} participants, seed {seed} "
            f"(fesdiagram cohort, generator {GENERATOR_VERSION}). Same N and seed: the same "
            "files, byte for byte.\n")
    return head + yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100,
                                 default_flow_style=None)


def _relative(file: Path) -> str:
    try:
        return str(Path(file).resolve().relative_to(PROTOCOL_DIR.parent))
    except ValueError:
        return str(file)
