"""Fuzz the CLI's readers: random and mutated bytes of a real video and of real .mcap/.rrd/.poses.csv files.

Every case must end in success or in the one-line error (InputError → `stickgait: error: …`, exit 2),
never in another exception, a crash or a hang. Most cases run in-process in one worker (this file run
with --worker), which calls `stickgait.main` exactly as the console program does; the worker lives in
its own process so that a hang (timeout) or a crash of native code is caught and blamed on its case. A
handful of cases also go through the real subprocess CLI. Seeded: a failure names its case, which
reproduces with the same seed.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import queue
import random
import shutil
import subprocess
import sys
import tempfile
import threading
import traceback
from pathlib import Path

import pytest
from conftest import ROOT, run_cli

# Fixed, so a failure reproduces; STICKGAIT_FUZZ_SEED and STICKGAIT_FUZZ_SCALE (a multiplier of the case
# counts) run other and longer campaigns by hand.
SEED = int(os.environ.get("STICKGAIT_FUZZ_SEED", "20261214"))
SCALE = float(os.environ.get("STICKGAIT_FUZZ_SCALE", "1"))
CASE_TIMEOUT = 30.0  # s: a normal case takes well under a second; past this it is a hang
DAMAGED_INPUT = 3  # stickgait's exit status for a damaged video whose first frames were still tracked
MAGIC = {".avi": b"RIFF", ".mp4": b"\x00\x00\x00\x1cftypisom", ".mcap": b"\x89MCAP0\r\n", ".rrd": b"RRF2",
         ".poses.csv": b"frame,time_s,status,energy,"}


# ---------------------------------------------------------------- the worker (runs in its own process)

def run_case(argv: list[str], err_fd: int) -> dict:
    """stickgait.main(argv) in this process: exit code, what it printed on stderr, and any exception."""
    import stickgait

    out, err = io.StringIO(), io.StringIO()
    start = os.lseek(err_fd, 0, os.SEEK_END)
    result: dict = {"rc": None, "exception": None}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            result["rc"] = stickgait.main(argv)
    except BaseException:  # noqa: BLE001 - anything escaping main is the failure being looked for
        result["exception"] = traceback.format_exc()
    os.lseek(err_fd, start, os.SEEK_SET)
    native = os.read(err_fd, 1 << 16).decode(errors="replace")
    result.update(stderr=err.getvalue(), native_stderr=native, stdout=out.getvalue()[-2000:])
    return result


def worker(log_path: str) -> None:
    """Read one JSON argv per line on stdin, answer one JSON result per line on stdout."""
    # Native libraries write to file descriptors 1 and 2: both go to a log, read back per case (and by
    # the parent when this process dies); the answers go out on a copy of the original stdout.
    answer = os.fdopen(os.dup(1), "w")
    log = os.open(log_path, os.O_RDWR | os.O_CREAT | os.O_APPEND)
    os.dup2(log, 1)
    os.dup2(log, 2)
    sys.stdout = sys.stderr = io.StringIO()
    for line in sys.stdin:
        answer.write(json.dumps(run_case(json.loads(line), 2)) + "\n")
        answer.flush()


# ---------------------------------------------------------------- the parent side

class Worker:
    """The worker process, restarted after a hang or a crash."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self.answers: queue.Queue = queue.Queue()
        self.log = Path(tempfile.mkdtemp(prefix="stickgait_fuzz_")) / "worker.log"

    def start(self) -> None:
        env = dict(os.environ, OMP_NUM_THREADS="1")
        self.log.unlink(missing_ok=True)
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker", str(self.log)], cwd=ROOT, env=env,
                                     text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL)
        proc, answers = self.proc, queue.Queue()
        self.answers = answers

        def pump() -> None:
            for line in proc.stdout:
                answers.put(json.loads(line))
            answers.put(None)  # the worker died

        threading.Thread(target=pump, daemon=True).start()

    def run(self, argv: list[str], timeout: float = CASE_TIMEOUT) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.proc.stdin.write(json.dumps([str(a) for a in argv]) + "\n")
        self.proc.stdin.flush()
        try:
            answer = self.answers.get(timeout=timeout)
        except queue.Empty:
            self.stop()
            return {"failure": f"hang: no answer within {timeout:.0f} s"}
        if answer is None:
            code = self.proc.wait()
            self.proc = None
            tail = self.log.read_text(errors="replace")[-1500:] if self.log.exists() else ""
            return {"failure": f"the worker process died (exit {code}); its output ended:\n{tail}"}
        return answer

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


@pytest.fixture(scope="module")
def worker_process():
    w = Worker()
    yield w
    w.stop()
    shutil.rmtree(w.log.parent, ignore_errors=True)


def problem(answer: dict, path: Path, allowed: tuple[int, ...]) -> str | None:
    """What is wrong with a case's outcome (None: success, or exactly the one-line error naming the file)."""
    if "failure" in answer:
        return answer["failure"]
    if answer["exception"]:
        return "exception escaped:\n" + answer["exception"]
    if answer["native_stderr"].strip():
        return f"native code wrote to stderr: {answer['native_stderr'][:500]!r}"
    rc, lines = answer["rc"], answer["stderr"].strip().splitlines()
    if rc == 2:
        if len(lines) != 1 or not lines[0].startswith("stickgait: error: ") or str(path) not in lines[0]:
            return f"not a one-line error naming {path}: {answer['stderr'][:500]!r}"
        return None
    if rc not in allowed:
        return f"exit code {rc}: {answer['stderr'][:500]!r}"
    if any(not line.startswith("stickgait: warning: ") for line in lines):
        return f"stray output on stderr: {answer['stderr'][:500]!r}"
    return None


# ---------------------------------------------------------------- mutations

def mutate(data: bytes, rng: random.Random, suffix: str) -> tuple[str, bytes]:
    """One seeded mutation of `data`: (what was done, the bytes)."""
    n = len(data)
    kind = rng.choice(["random", "random_magic", "bitflips", "smash", "truncate", "insert", "delete",
                       "duplicate", "bitflips", "truncate", "insert"])
    if kind == "random":
        size = rng.choice([0, 1, 7, 64, rng.randrange(4096)])
        return f"random {size} bytes", rng.randbytes(size)
    if kind == "random_magic":
        return "magic + random", MAGIC[suffix] + rng.randbytes(rng.randrange(2048))
    if kind == "bitflips":
        out = bytearray(data)
        flips = [rng.randrange(n * 8) for _ in range(rng.choice([1, 2, 8, 64]))]
        for bit in flips:
            out[bit // 8] ^= 1 << (bit % 8)
        return f"flip bits {flips[:8]}{'…' if len(flips) > 8 else ''}", bytes(out)
    if kind == "smash":
        at, size = rng.randrange(n), rng.choice([4, 16, 256])
        return f"smash {size} bytes at {at}", data[:at] + rng.randbytes(size) + data[at + size:]
    if kind == "truncate":
        at = rng.randrange(n)
        return f"truncate at {at} of {n}", data[:at]
    if kind == "insert":
        at, size = rng.randrange(n + 1), rng.choice([1, 3, 16, 512])
        return f"insert {size} junk bytes at {at}", data[:at] + rng.randbytes(size) + data[at:]
    if kind == "delete":
        at, size = rng.randrange(n), rng.choice([1, 8, 300])
        return f"delete {size} bytes at {at}", data[:at] + data[at + size:]
    at, size = rng.randrange(n), rng.choice([16, 1000])
    return f"duplicate {size} bytes at {at}", data[:at + size] + data[at:]


def cases(seed_file: Path, count: int, label: str):
    """(index, description, mutated bytes) of `count` seeded mutations of a file."""
    suffix = ".poses.csv" if seed_file.name.endswith(".poses.csv") else seed_file.suffix
    data = seed_file.read_bytes()
    for i in range(count):
        rng = random.Random(f"{SEED}/{label}/{i}")
        what, mutated = mutate(data, rng, suffix)
        yield i, what, mutated


# ---------------------------------------------------------------- the real files fuzzed

@pytest.fixture(scope="module")
def seeds(tmp_path_factory, worker_process) -> dict[str, Path]:
    """A short rendered walk as .avi (MJPG) and .mp4, its background, and its three recordings."""
    import cv2

    from tracker.scene import SceneParams, render_scene

    root = tmp_path_factory.mktemp("fuzz_seeds")
    scene = render_scene(SceneParams(width=96, height=90, n_frames=10, seed=3))
    files = {"background": root / "background.png"}
    cv2.imwrite(str(files["background"]), scene.background)
    for suffix, fourcc in ((".avi", "MJPG"), (".mp4", "mp4v")):
        path = root / f"walk{suffix}"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 30, (96, 90))
        for frame in scene.frames:
            writer.write(frame)
        writer.release()
        files[suffix] = path
    answer = worker_process.run(["track", files[".avi"], "--out", root, "--name", "walk"])
    assert answer.get("rc") == 0, answer
    for suffix in (".mcap", ".rrd", ".poses.csv"):
        files[suffix] = root / f"walk{suffix}"
        assert files[suffix].stat().st_size > 0
    return files


def fuzz(worker_process, seed_file: Path, count: int, label: str, tmp: Path, argv, allowed=(0,)) -> None:
    """Run `count` mutations of seed_file through argv(path) in the worker; fail listing every bad case."""
    failures = []
    count = max(1, round(count * SCALE))
    name = "case.poses.csv" if seed_file.name.endswith(".poses.csv") else f"case{seed_file.suffix}"
    for i, what, data in cases(seed_file, count, label):
        path = tmp / f"{i:03d}" / name
        path.parent.mkdir()
        path.write_bytes(data)
        answer = worker_process.run(argv(path))
        why = problem(answer, path, allowed)
        if why:
            failures.append(f"[seed {SEED}, {label} case {i}: {what}; kept as {path}] {why}")
        else:
            path.unlink()  # keep only what failed
    assert not failures, f"{len(failures)} of {count} cases failed:\n" + "\n".join(failures)


@pytest.mark.parametrize("suffix, count", [(".mcap", 120), (".rrd", 120), (".poses.csv", 120)])
def test_inspect_survives_damaged_recordings(seeds, worker_process, tmp_path, suffix, count):
    fuzz(worker_process, seeds[suffix], count, f"inspect{suffix}", tmp_path, lambda p: ["inspect", p])


@pytest.mark.parametrize("suffix, count", [(".avi", 40), (".mp4", 30)])
def test_track_survives_damaged_videos(seeds, worker_process, tmp_path, suffix, count):
    def argv(path: Path) -> list:
        background = ["--background", seeds["background"]] if int(path.parent.name) % 2 else []
        return ["track", path, "--max-frames", "3", "--out", path.parent / "out", *background]

    fuzz(worker_process, seeds[suffix], count, f"track{suffix}", tmp_path, argv, (0, DAMAGED_INPUT))


def test_seed_files_are_read_whole(seeds, worker_process):
    """The unmutated seeds succeed: the fuzz cases start from files the readers accept."""
    for suffix in (".mcap", ".rrd", ".poses.csv"):
        answer = worker_process.run(["inspect", seeds[suffix]])
        assert answer.get("rc") == 0 and "10 frames" in answer["stdout"], answer
    for suffix in (".avi", ".mp4"):
        answer = worker_process.run(["track", seeds[suffix], "--out", seeds[suffix].parent / "whole",
                                     "--no-rrd", "--no-mcap"])
        assert answer.get("rc") == 0 and answer["stdout"].startswith("10 frames"), answer


# Chosen for varied mutations: bit flips (.mcap, .rrd), inserted junk (.csv), a cut (.avi), flips (.mp4).
SUBPROCESS_CASES = [(".mcap", 4), (".rrd", 4), (".poses.csv", 7), (".avi", 6), (".mp4", 13)]


@pytest.mark.parametrize("suffix, index", SUBPROCESS_CASES)
def test_real_cli_on_mutated_files(seeds, tmp_path, suffix, index):
    """A few mutations through the real console program: exit code, one stderr line, no traceback."""
    label = f"cli{suffix}"
    _, what, data = next(c for c in cases(seeds[suffix], index + 1, label) if c[0] == index)
    path = tmp_path / ("case.poses.csv" if suffix == ".poses.csv" else f"case{suffix}")
    path.write_bytes(data)
    if suffix in (".avi", ".mp4"):
        result = run_cli("track", path, "--max-frames", "3", "--out", tmp_path / "out", timeout=CASE_TIMEOUT)
    else:
        result = run_cli("inspect", path, timeout=CASE_TIMEOUT)
    answer = {"rc": result.returncode, "exception": None, "native_stderr": "", "stderr": result.stderr}
    assert "Traceback" not in result.stderr, f"{what}: {result.stderr}"
    why = problem(answer, path, (0, DAMAGED_INPUT) if suffix in (".avi", ".mp4") else (0,))
    assert why is None, f"[seed {SEED}, {label} case {index}: {what}] {why}"


if __name__ == "__main__" and sys.argv[1:2] == ["--worker"]:
    sys.path.insert(0, str(ROOT))
    worker(sys.argv[2])
