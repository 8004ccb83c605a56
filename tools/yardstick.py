"""The exact front as the GA's yardstick, enumerated by a process of its own while the GA runs.

On two cores it costs the run no wall time: it takes about as long as the GA. The child is a
plain interpreter that imports only the scenario loader, the kind and the enumeration (not the
CLI and the runner, as a multiprocessing child would), reads the scenario's YAML on stdin and
writes the pickled result to a file; it runs in its own session, so a Ctrl-C at the terminal
reaches only the run, which stops it. Its priority is the run's: lowered, it would finish after
the GA and the run would wait for it.

    python -m tools.yardstick < scenario.yaml > result.pickle
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import tempfile
import time

from bridge.background import last_words, start
from optim.result import GAResult
from sim.core.config import ScenarioBase
from sim.core.scenario import dump_scenario


class ExactBeside:
    """Starts the child at once; `result()` waits for it, `close()` stops it if still running."""

    def __init__(self, config: ScenarioBase) -> None:
        self.t0 = time.perf_counter()
        self._out = tempfile.TemporaryFile()  # noqa: SIM115 (closed by close())
        proc, self._err = start("tools.yardstick", stdout=self._out)
        self._proc: subprocess.Popen[bytes] | None = proc
        assert proc.stdin is not None
        with proc.stdin as stdin:
            stdin.write(dump_scenario(config).encode())

    def result(self, timing: dict[str, float]) -> GAResult:
        """The exact set (raises if the child failed, with its last words)."""
        assert self._proc is not None, "result() after close()"
        t = time.perf_counter()
        try:
            code = self._proc.wait()
            if code != 0:
                why = last_words(self._err, code)
                raise RuntimeError(f"the exact enumeration beside the GA failed: {why}")
            self._out.seek(0)
            exact: GAResult = pickle.load(self._out)
        finally:
            self.close()
        timing["exact_s"] = time.perf_counter() - self.t0  # beside the GA: wall time overlaps
        timing["exact_wait_s"] = time.perf_counter() - t  # what the run waited for it
        timing["exact_evals"] = exact.n_evals
        return exact

    def close(self) -> None:
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        self._out.close()
        self._err.close()


def main() -> None:
    from optim.exact import solve_exact_of
    from sim.core.scenario import parse_scenario

    config = parse_scenario(sys.stdin.read(), "<yardstick>")
    pickle.dump(solve_exact_of(config), sys.stdout.buffer, protocol=pickle.HIGHEST_PROTOCOL)


if __name__ == "__main__":
    main()
