"""Coverage-guided fuzzing of every reader and of the command line (issue 12: bad input never
costs data).

Each target turns the fuzzer's bytes into one input (a file for a reader; for a command, the
file of one of its input slots, or its argument list) and checks the invariant of
tests/fuzzing/: a reader returns a sound result or raises InputError naming the file; a
command exits 0 with complete outputs or 2 with one line naming the file or option; nothing
else is raised, nothing hangs, no input changes, no partial output stays. Every distinct
violation's first input goes to bench/fuzz-findings/ (TARGET-KIND-HASH.bin, and .txt saying
what broke); `--replay FILE` runs a saved input again.

The engine is atheris (libFuzzer on Python coverage of the estimator package) when it is
installed (`pip install -e '.[fuzz]'`), else Hypothesis generating the same targets' inputs
from the structured strategies of tests/fuzzing/strategies.py. Targets run one after
another, each in its own process with a memory cap, and share --seconds of wall time
(default 60).

    .venv/bin/python bench/fuzz.py                       # all targets, 60 s in all
    .venv/bin/python bench/fuzz.py --seconds 20 --targets load_rig,cli_estimate
    .venv/bin/python bench/fuzz.py --replay bench/fuzz-findings/load_rig-exception-1a2b3c4d.bin

Exit status 1 when anything was found.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import os
import random
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

    from tests.fuzzing import Violation

FINDINGS = ROOT / "bench" / "fuzz-findings"
READER_TARGETS = ["read_table", "read_recording", "read_recording_rig", "read_poses", "load_rig",
                  "load_iron", "load_fit", "read_json"]
#: command target → (tests/fuzzing.COMMANDS name, the input slots its first byte chooses from)
CLI_TARGETS = {"cli_estimate": ("estimate", ["rec", "rig", "iron", "fit"]),
               "cli_calibrate_iron": ("calibrate_iron", ["figure8", "rig"]),
               "cli_calibrate_fit": ("calibrate_fit", ["gesture", "rig"]),
               "cli_simulate": ("simulate", ["rig"])}
ARGV_TARGET = "cli_argv"
#: The input's format, for the structure-aware mutator: JSON, CSV, or an argument list.
FORMATS = {**{t: "json" for t in ("load_rig", "load_iron", "load_fit", "read_json")},
           **{t: "csv" for t in ("read_table", "read_recording", "read_recording_rig",
                                 "read_poses")}, ARGV_TARGET: "argv"}
TARGETS = [*READER_TARGETS, *CLI_TARGETS, ARGV_TARGET]
#: The address space a worker may add after its imports: a bigger allocation is a finding
#: (MemoryError), not a machine that swaps.
MEMORY_BYTES = 3 << 30
#: cli_argv: tokens '@slot' stand for the workspace's files, '@out' for a fresh output,
#: '@missing' for a file in a folder that does not exist.
ARGV_SEEDS = [
    "estimate\n@rec\n--rig\n@rig\n-o\n@out\n--quiet",
    "estimate\n@rec\n--rig\n@rig\n--iron\n@iron\n--fit\n@fit\n-o\n@out\n--fingers\nindex\n"
    "--sensors\ns0,s1,s2\n--prior\nfilter\n--noise-ut\n0.5",
    "estimate\n@rec\n--rig\n@rig\n-o\n@rec",
    "calibrate\niron\n@figure8\n-o\n@out\n--min-coverage\n0\n--quiet",
    "calibrate\niron\n@figure8\n--rig\n@rig\n-o\n@missing\n--method\nnaive",
    "calibrate\nfit\n@gesture\n--rig\n@rig\n-o\n@out\n--method\nthesis\n--quiet",
    "simulate\n--duration\n0.2\n-o\n@out\n--imu\n--earth-field-ut\n40",
    "simulate\n--rig\n@rig\n--duration\n0.2\n--rate\n20\n-o\n@out\n--measured-rig\n@missing",
    "simulate\n--motion\nfist\n--duration\n0.1\n-o\n@out\n--truth\n@rig",
]

ARGV_VALUES = ["nan", "inf", "-1", "0", "1e9", "1e300", "x", "", "@rig", "@rec", "@out",
               "@missing", "@fit", "@iron", "index,index", "s9", "--quiet", "--help", "dipole",
               "bfgs", "none", "imu", "static"]
ARGV_FLAGS = ["--rig", "--iron", "--fit", "-o", "--truth", "--measured-rig", "--true-iron",
              "--duration", "--rate", "--noise-ut", "--accel-psd", "--abd-prior-deg", "--fingers",
              "--sensors", "--method", "--model", "--prior", "--background", "--glide",
              "--min-coverage", "--dropout", "--seed", "--motion", "--orientation"]


# --- the targets -------------------------------------------------------------------------------


@dataclass
class Target:
    """One thing to fuzz: bytes → the violation of the invariant, or None."""

    name: str
    check: Callable[[Path, bytes], Violation | None]  # (scratch folder, input)
    seeds: Callable[[], list[bytes]]
    strategy: Callable[[], SearchStrategy[bytes]]  # for the Hypothesis engine


def make_target(name: str) -> Target:
    """The target called `name` (tests.fuzzing must be importable: after instrumentation)."""
    from hypothesis import strategies as st

    from tests import fuzzing

    if name in READER_TARGETS:
        seed = fuzzing.READER_SEEDS[name]
        structured = (fuzzing.mutated_json if name.startswith("load") or name == "read_json"
                      else fuzzing.mutated_csv)
        parsed: Any = (json.loads(seed()) if structured is fuzzing.mutated_json else
                       [line.split(",") for line in seed().decode().splitlines()])

        def check_reader(folder: Path, data: bytes) -> Violation | None:
            path = folder / ("input.json" if structured is fuzzing.mutated_json else "input.csv")
            path.write_bytes(data)
            return fuzzing.check_reader(name, path)

        return Target(name, check_reader, lambda: [seed()],
                      lambda: structured(parsed) | fuzzing.byte_damage(seed()) | st.binary())

    if name in CLI_TARGETS:
        command, slots = CLI_TARGETS[name]

        def check_command(folder: Path, data: bytes) -> Violation | None:
            slot = slots[data[0] % len(slots)] if data else slots[0]
            files = fuzzing.write_workspace(folder, {slot: data[1:]})
            return fuzzing.run_command(command, folder, files)

        def slot_strategy() -> SearchStrategy[bytes]:
            seeds = fuzzing.seed_files()
            options = []
            for i, slot in enumerate(slots):
                if slot in ("rig", "iron", "fit"):
                    content = fuzzing.mutated_json(json.loads(seeds[slot]))
                else:
                    lines = seeds[slot].decode().splitlines()
                    content = fuzzing.mutated_csv([line.split(",") for line in lines])
                options.append(st.tuples(st.just(bytes([i])), content).map(b"".join))
            return st.one_of(options)

        return Target(name, check_command,
                      lambda: [bytes([i]) + fuzzing.seed_files()[s] for i, s in enumerate(slots)],
                      slot_strategy)

    if name == ARGV_TARGET:
        return Target(name, check_argv, lambda: [s.encode() for s in ARGV_SEEDS], argv_strategy)
    raise SystemExit(f"fuzz.py: unknown target {name!r} (known: {', '.join(TARGETS)})")


def check_argv(folder: Path, data: bytes) -> Violation | None:
    """Any argument list, '@' tokens standing for files in a fresh workspace; the command runs
    there, and no path the fuzzer writes leaves it."""
    from tests import fuzzing

    files = fuzzing.write_workspace(folder)
    places = {f"@{slot}": str(path) for slot, path in files.items()}
    places.update({"@out": str(folder / "out.csv"), "@out2": str(folder / "out2.json"),
                   "@missing": str(folder / "nowhere" / "out.csv")})
    tokens = data.decode("utf-8", "replace").split("\n")
    # no '/' of the fuzzer's own: every path it makes is relative to the workspace (the cwd)
    argv = [places.get(token, token.replace("\x00", "").replace("/", "_")) for token in tokens]
    argv = argv[:40]
    return fuzzing.check_cli(argv, folder, None, ARGV_TARGET)


def argv_strategy() -> SearchStrategy[bytes]:
    """Argument lists from the seeds with options added, dropped or given odd values."""
    from hypothesis import strategies as st

    values = st.sampled_from(ARGV_VALUES) | st.text(max_size=6)
    flags = st.sampled_from(ARGV_FLAGS)

    @st.composite
    def argv(draw: st.DrawFn) -> bytes:
        tokens = draw(st.sampled_from(ARGV_SEEDS)).split("\n")
        for _ in range(draw(st.integers(min_value=0, max_value=3))):
            at = draw(st.integers(min_value=1, max_value=len(tokens)))
            if draw(st.booleans()) and len(tokens) > 2:
                del tokens[at - 1]
            else:
                tokens[at:at] = [draw(flags), draw(values)]
        return "\n".join(tokens).encode("utf-8", "surrogatepass")

    return argv()


# --- structure-aware mutation for atheris ---------------------------------------------------


def mutate_structured(kind: str, data: bytes, rng: random.Random) -> bytes | None:
    """A mutation that keeps the input's format (JSON, CSV, argument list) and puts in a value
    that breaks readers; None when the input has lost its format (bytes mutation then)."""
    from tests import fuzzing

    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    if kind == "json":
        try:
            doc = json.loads(text)
        except (ValueError, RecursionError):
            return None
        slots = fuzzing.slots_of(doc)
        value = rng.choice([*fuzzing.JSON_TOKENS, "deep", "huge"])
        if value == "deep":
            depth = rng.choice([10, 500, 1500, 5000])
            value = "[" * depth + "1" + "]" * depth
        elif value == "huge":
            value = "1" + "0" * rng.choice([309, 400, 4400])
        if not slots:
            return value.encode()
        container, key = rng.choice(slots)
        if rng.random() < 0.2 and isinstance(container, dict):
            del container[key]
            return json.dumps(doc).encode()
        container[key] = "@@value@@"
        return json.dumps(doc).replace('"@@value@@"', value, 1).encode("utf-8", "surrogatepass")
    if kind == "csv":
        rows = [line.split(",") for line in text.split("\n")]
        r = rng.randrange(len(rows))
        how = rng.random()
        if how < 0.6 and rows[r]:
            rows[r][rng.randrange(len(rows[r]))] = rng.choice(fuzzing.CELL_TOKENS)
        elif how < 0.8:
            rows.insert(r, list(rows[r]))
        else:
            del rows[r]
        return "\n".join(",".join(row) for row in rows).encode("utf-8", "surrogatepass")
    tokens = text.split("\n")
    at = rng.randrange(len(tokens) + 1)
    tokens[at:at] = [rng.choice(ARGV_FLAGS), rng.choice(ARGV_VALUES)]
    return "\n".join(tokens).encode("utf-8", "surrogatepass")


def custom_mutator(kind: str | None, slots: list[str] | None) -> Callable[[bytes, int, int], bytes]:
    """libFuzzer's mutation half the time, the structure-aware one the other half; a command
    target's first byte (which of its `slots` the rest is) is kept."""
    import atheris

    def mutate(data: bytes, max_size: int, seed: int) -> bytes:
        rng = random.Random(seed)
        head, body = (data[:1], data[1:]) if slots and data else (b"", data)
        fmt = kind
        if slots and head:
            fmt = "json" if slots[head[0] % len(slots)] in ("rig", "iron", "fit") else "csv"
        if fmt and rng.random() < 0.5:
            out = mutate_structured(fmt, body, rng)
            if out is not None and len(head) + len(out) <= max_size:
                return head + out
        return head + bytes(atheris.Mutate(body, max(1, max_size - len(head))))

    return mutate


# --- a worker: one target, one engine, one process ------------------------------------------


class Worker:
    """Runs one target's inputs, counts them, and writes each distinct finding's first input
    and the stats (a JSON file the driver reads; libFuzzer ends without atexit)."""

    def __init__(self, target: Target, findings: Path, stats: Path, deadline: float,
                 corpus: Path) -> None:
        self.target = target
        self.corpus = corpus
        self.findings = findings
        self.stats = stats
        self.deadline = deadline
        self.tried = 0
        self.found: dict[str, dict[str, Any]] = {}
        self.scratch = Path(tempfile.mkdtemp(prefix=f"maghand-fuzz-{target.name}-"))
        self.last_write = 0.0

    def __call__(self, data: bytes) -> None:
        if time.time() > self.deadline:
            self.finish()
        self.tried += 1
        folder = self.scratch / str(self.tried)
        folder.mkdir()
        try:
            violation = self.target.check(folder, data)
        except Exception as exc:  # a fault of the harness itself: reported, not hidden
            from tests.fuzzing import Violation

            violation = Violation(self.target.name, "harness error",
                                  "".join(traceback.format_exception(exc))[-600:])
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if violation is not None:
            self.record(violation, data)
        if time.time() - self.last_write > 1.0:
            self.write_stats()

    def record(self, violation: Violation, data: bytes) -> None:
        entry = self.found.get(violation.key)
        if entry is not None:
            entry["count"] += 1
            return
        digest = hashlib.sha256(violation.key.encode()).hexdigest()[:8]
        stem = f"{self.target.name}-{violation.kind.replace(' ', '_')}-{digest}"
        self.findings.mkdir(parents=True, exist_ok=True)
        (self.findings / f"{stem}.bin").write_bytes(data)
        (self.findings / f"{stem}.txt").write_text(
            f"{violation}\n\ntarget: {self.target.name}\nkind: {violation.kind}\n"
            f"where: {violation.where}\ninput: {stem}.bin ({len(data)} bytes)\n"
            f"replay: .venv/bin/python bench/fuzz.py --replay bench/fuzz-findings/{stem}.bin\n",
            encoding="utf-8")
        self.found[violation.key] = {"count": 1, "file": f"{stem}.bin", "kind": violation.kind,
                                     "where": violation.where, "detail": violation.detail[:400],
                                     "size": len(data)}
        self.write_stats()

    def write_stats(self) -> None:
        self.last_write = time.time()
        text = json.dumps({"target": self.target.name, "tried": self.tried,
                           "findings": list(self.found.values())})
        self.stats.with_suffix(".tmp").write_text(text)
        self.stats.with_suffix(".tmp").replace(self.stats)

    def finish(self) -> None:
        self.write_stats()
        shutil.rmtree(self.scratch, ignore_errors=True)
        shutil.rmtree(self.corpus, ignore_errors=True)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def cap_memory(extra_bytes: int) -> None:
    """Let this process's address space grow by extra_bytes beyond what it has now."""
    used = int(Path("/proc/self/status").read_text().split("VmSize:")[1].split()[0]) * 1024
    resource.setrlimit(resource.RLIMIT_AS, (used + extra_bytes, used + extra_bytes))


def run_worker(name: str, engine: str, findings: Path, stats: Path, deadline: float) -> None:
    """Fuzz one target until the deadline (Unix time), then exit."""
    for module in ("numpy", "scipy.optimize", "scipy.spatial.transform", "hypothesis"):
        importlib.import_module(module)  # before instrumentation: only the project is traced

    os.environ["MAGHAND_NO_PROGRESS"] = "1"
    if engine == "atheris":
        import atheris

        with atheris.instrument_imports(include=["estimator"]):
            importlib.import_module("tests.fuzzing")  # and through it the estimator package
    target = make_target(name)
    corpus = Path(tempfile.mkdtemp(prefix=f"maghand-corpus-{name}-"))
    for i, seed in enumerate(target.seeds()):
        (corpus / f"seed-{i}").write_bytes(seed)
    worker = Worker(target, findings, stats, deadline, corpus)
    worker.write_stats()
    cap_memory(MEMORY_BYTES)
    remaining = max(1, int(deadline - time.time()) + 5)
    if engine == "atheris":
        longest = max(len(s) for s in target.seeds())
        atheris.Setup([sys.argv[0], f"-max_total_time={remaining}", "-timeout=0",
                       "-handle_alrm=0", "-rss_limit_mb=0", f"-max_len={max(4096, 2 * longest)}",
                       "-print_final_stats=0", str(corpus)], worker,
                      custom_mutator=custom_mutator(FORMATS.get(name), CLI_TARGETS.get(name, ("", None))[1]))
        atheris.Fuzz()
    else:
        from hypothesis import HealthCheck, Phase, given, settings

        for seed in target.seeds():
            worker(seed)

        @settings(max_examples=50, deadline=None, database=None, phases=[Phase.generate],
                  suppress_health_check=list(HealthCheck))
        @given(target.strategy())
        def batch(data: bytes) -> None:
            worker(data)

        while True:  # the worker exits at the deadline
            batch()
    worker.finish()


# --- the driver -------------------------------------------------------------------------------


def engine_available() -> str:
    try:
        import atheris  # noqa: F401
    except ImportError:
        return "hypothesis"
    return "atheris"


def drive(targets: list[str], seconds: float, engine: str, findings: Path) -> int:
    """Run the targets one after another within `seconds`; print what each tried and found."""
    start = time.time()
    results = []
    logs = Path(tempfile.mkdtemp(prefix="maghand-fuzz-logs-"))
    env = {**os.environ, "MAGHAND_NO_PROGRESS": "1", "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    print(f"fuzzing {len(targets)} targets for {seconds:g} s with {engine}; findings in "
          f"{findings}", flush=True)
    for i, name in enumerate(targets):
        deadline = start + seconds * (i + 1) / len(targets)
        stats = logs / f"{name}.json"
        log = logs / f"{name}.log"
        with log.open("wb") as out:
            proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker",
                                     name, "--engine", engine, "--findings", str(findings),
                                     "--stats", str(stats), "--deadline", str(deadline)],
                                    stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
            try:
                proc.wait(timeout=max(1.0, deadline - time.time()) + 30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        data: dict[str, Any] = {"tried": 0, "findings": []}
        if stats.exists():
            data = json.loads(stats.read_text())
        if proc.returncode not in (0, None) and not data["findings"]:
            tail = log.read_text(errors="replace").strip().splitlines()[-5:]
            data["findings"].append({"count": 1, "kind": f"worker exit {proc.returncode}",
                                     "where": "", "detail": " | ".join(tail), "file": "",
                                     "size": 0})
        results.append((name, data))
        found = sum(f["count"] for f in data["findings"])
        print(f"  {name:20s} {data['tried']:8d} inputs  {len(data['findings']):2d} distinct "
              f"findings ({found} inputs)", flush=True)
    shutil.rmtree(logs, ignore_errors=True)
    total = sum(len(d["findings"]) for _, d in results)
    print(f"\n{sum(d['tried'] for _, d in results)} inputs in {time.time() - start:.0f} s; "
          f"{total} distinct findings")
    for name, data in results:
        for f in data["findings"]:
            print(f"- {name}: {f['kind']} ×{f['count']}  {f['where']}\n    {f['detail'][:240]}"
                  f"\n    input: {f['file']} ({f['size']} bytes)")
    return 1 if total else 0


def replay(path: Path) -> int:
    """Run a saved finding's input again through its target; print the result."""
    name = next((t for t in sorted(TARGETS, key=len, reverse=True)
                 if path.name.startswith(t + "-")), None)
    if name is None:
        raise SystemExit(f"fuzz.py: {path.name} does not start with a target name")
    target = make_target(name)
    with tempfile.TemporaryDirectory(prefix="maghand-replay-") as folder:
        violation = target.check(Path(folder), path.read_bytes())
    print(violation or f"{name}: no violation (fixed?)")
    return 1 if violation else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=60.0,
                        help="wall time in all, split over the targets (default 60)")
    parser.add_argument("--targets", help=f"comma-separated, default all: {','.join(TARGETS)}")
    parser.add_argument("--engine", choices=("auto", "atheris", "hypothesis"), default="auto",
                        help="auto: atheris when installed, else Hypothesis")
    parser.add_argument("--findings", type=Path, default=FINDINGS,
                        help="folder for the inputs that broke the invariant")
    parser.add_argument("--replay", type=Path, help="run one saved finding again")
    parser.add_argument("--list", action="store_true", help="list the targets")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--stats", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--deadline", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    engine = engine_available() if args.engine == "auto" else args.engine
    if args.list:
        print("\n".join(TARGETS))
        return 0
    if args.replay:
        return replay(args.replay)
    if args.worker:
        run_worker(args.worker, engine, args.findings, args.stats, args.deadline)
        return 0
    targets = args.targets.split(",") if args.targets else TARGETS
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        parser.error(f"unknown target {unknown[0]!r} (see --list)")
    if engine == "hypothesis" and args.engine == "auto":
        print("atheris is not installed (pip install -e '.[fuzz]'): Hypothesis generates the "
              "inputs instead, without coverage guidance", file=sys.stderr)
    return drive(targets, args.seconds, engine, args.findings)


if __name__ == "__main__":
    sys.exit(main())
