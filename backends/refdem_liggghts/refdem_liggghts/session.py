"""A LIGGGHTS process driven command by command through its standard input.

Stop rules that depend on the state (overflow of the sump, the pile at rest) need decisions
between pieces of a run, with the same logic the reference uses.  So instead of a fixed
input file, the backend keeps LIGGGHTS running, sends it commands, and after each batch
asks it to ``print`` a marker line with the values it needs.  Every command sent is also
written to ``in.refdem`` in the run folder: that transcript replays the same run with
``liggghts -in in.refdem``.

Why ``stdbuf -oL``: LIGGGHTS writes its screen output through C stdio, which is block-
buffered into a pipe, so a ``print`` would sit in the buffer until the next run flushed it.
Line buffering delivers each line as it is written.  Under ``mpirun`` only rank 0 reads
standard input and writes the screen, and Open MPI forwards both.
"""
from __future__ import annotations

import os
import select
import shutil
import subprocess
import time
from pathlib import Path

from refdem.errors import BackendError

MARKER = "REFDEM_DONE"


class LiggghtsSession:
    """One running LIGGGHTS process.  ``query(commands, values)`` sends the commands, then
    waits until LIGGGHTS has executed them and returns the requested ``values`` (LIGGGHTS
    variable expressions such as ``"${step}"`` or ``"$(f_ins[1])"``) as floats."""

    def __init__(self, binary: str, run_dir: Path, mpi_ranks: int = 1, timeout: float | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.timeout = timeout
        cmd = [binary, "-echo", "none", "-log", "log.liggghts"]
        if shutil.which("stdbuf"):
            cmd = ["stdbuf", "-oL"] + cmd
        if mpi_ranks > 1:
            cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(mpi_ranks)] + cmd
        self.transcript = open(self.run_dir / "in.refdem", "w")
        self.transcript.write("# written by refdem (refdem_liggghts); replay: liggghts -in in.refdem\n")
        self.proc = subprocess.Popen(cmd, cwd=self.run_dir, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, bufsize=0)
        self.output = bytearray()   # everything LIGGGHTS wrote, kept for error messages
        self._pending = bytearray()

    # ------------------------------------------------------------------ talking
    def send(self, commands) -> None:
        """Send commands (a string or a list of lines) without waiting."""
        if isinstance(commands, str):
            commands = [commands]
        text = "".join(c.rstrip("\n") + "\n" for c in commands)
        self.transcript.write(text)
        try:
            self.proc.stdin.write(text.encode())
        except BrokenPipeError:
            self._fail("LIGGGHTS stopped reading its input")

    def query(self, commands=(), values=()) -> list[float]:
        """Send ``commands``, then a marker ``print`` of ``values``; wait for it and parse."""
        self.send(list(commands) + [f'print "{MARKER} ' + " ".join(values) + '"'])
        line = self._wait_for_marker()
        words = line.split()[1:]
        if len(words) != len(values):
            self._fail(f"could not read back {values} from {line!r}")
        return [float(w) for w in words]

    def _wait_for_marker(self) -> str:
        fd = self.proc.stdout.fileno()
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        while True:
            k = self._pending.find(MARKER.encode())
            if k >= 0 and self._pending.find(b"\n", k) >= 0:
                end = self._pending.find(b"\n", k)
                line = self._pending[k:end].decode(errors="replace")
                del self._pending[:end + 1]
                return line
            wait = 5.0 if deadline is None else max(0.0, min(5.0, deadline - time.monotonic()))
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                if self.proc.poll() is not None:
                    self._fail(f"LIGGGHTS exited (status {self.proc.returncode})")
                if deadline is not None and time.monotonic() >= deadline:
                    self._fail(f"LIGGGHTS did not answer within {self.timeout} s")
                continue
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                self.proc.wait()
                self._fail(f"LIGGGHTS exited (status {self.proc.returncode})")
            self.output += chunk
            del self.output[:-(1 << 16)]  # the last 64 kB are plenty for an error message
            self._pending += chunk
            if b"ERROR" in self._pending:
                time.sleep(0.2)  # let the rest of the message arrive
                self._fail("LIGGGHTS reported an error")

    # ------------------------------------------------------------------ memory
    def peak_memory_bytes(self) -> int | None:
        """Sum of the peak resident memory (VmHWM) of the LIGGGHTS processes (every MPI rank)
        started by this session, read from /proc while they run; None where /proc is absent."""
        proc = Path("/proc")
        if not proc.is_dir():
            return None
        parent, name = {}, {}
        for d in proc.iterdir():
            if not d.name.isdigit():
                continue
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            # "pid (comm) state ppid ...": comm may hold spaces, so split after the last ")"
            name[int(d.name)] = stat[stat.index("(") + 1:stat.rindex(")")]
            parent[int(d.name)] = int(stat[stat.rindex(")") + 2:].split()[1])
        total = 0
        for pid, comm in name.items():
            p, chain = pid, set()
            while p in parent and p not in chain and p != self.proc.pid:
                chain.add(p)
                p = parent[p]
            if p != self.proc.pid or not ("liggghts" in comm or comm.startswith("lmp")):
                continue
            try:
                for line in (proc / str(pid) / "status").read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        total += int(line.split()[1]) * 1024
            except OSError:
                pass
        return total or None

    # ------------------------------------------------------------------ ending
    def close(self) -> None:
        """Tell LIGGGHTS to quit and wait for it."""
        self.transcript.close()
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=60)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.kill()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def _fail(self, what: str):
        try:
            ready, _, _ = select.select([self.proc.stdout.fileno()], [], [], 0.1)
            if ready:
                self.output += os.read(self.proc.stdout.fileno(), 1 << 16)
        except (OSError, ValueError):
            pass
        self.kill()
        if not self.transcript.closed:
            self.transcript.close()
        log = self.run_dir / "log.liggghts"
        text = self.output.decode(errors="replace")
        if log.exists() and "ERROR" not in text:
            text += log.read_text(errors="replace")
        lines = [ln for ln in text.strip().splitlines() if ln.strip()]
        tail = "\n".join(lines[-15:])
        raise BackendError(f"{what} (run folder {self.run_dir}); last lines:\n{tail}")
