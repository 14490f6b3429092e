"""The ``bindelta`` command run inside the test process (tests import it as ``cli_runner``).

:func:`run_cli` calls the console script's own entry point, :func:`bindelta.cli.main`, with
``sys.argv``, the environment, stdout and stderr as a fresh process would give it, and
returns what :func:`subprocess.run` would: the exit code, stdout and stderr. It saves each
call the ~5 s a new process spends importing torch, torchvision and the CLI, which is most
of what a test of a one-line error costs.

What only a new process shows stays on ``subprocess`` in the tests that check it: the console
script and ``python cli.py`` themselves (test_cli.py), warnings raised while modules are
imported (test_reliability.py's test_no_warning_is_printed_before_the_one_line), which
modules a command imports (test_render_job.py's start-up test), signals and killed
parents (render workers, folder locks, kill -9 and resume), torchrun and Ray.

After each call the process is put back as a new one would leave it: the environment, the
``bindelta`` logger (the CLI installs its handler and level on it), ``-v``, the render
worker's kept GL context and the models kept from checking them.
"""
from __future__ import annotations

import contextlib
import io
import logging
import os
import subprocess
import sys


def run_cli(args, env: dict | None = None) -> subprocess.CompletedProcess:
    """``bindelta ARGS`` in this process, with ``env`` added to the environment (a value of
    None: the variable unset); returns a CompletedProcess (returncode, stdout, stderr) like
    ``subprocess.run(..., text=True)``."""
    from bindelta import cli
    from bindelta.assets.lookup import CHECKED
    from bindelta.render.workers import close_renderer

    argv = ["bindelta", *map(str, args)]
    saved_env, saved_argv = dict(os.environ), sys.argv
    logger = logging.getLogger("bindelta")
    saved_logger = (list(logger.handlers), logger.level, logger.propagate)
    out, err = io.StringIO(), io.StringIO()
    for k, v in (env or {}).items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = str(v)
    sys.argv = argv
    code = 0
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                cli.main()
            except SystemExit as exc:  # every command ends in one (click's standalone mode, main's exit codes)
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if not isinstance(exc.code, (int, type(None))):
                    err.write(f"{exc.code}\n")
    finally:
        sys.argv = saved_argv
        os.environ.clear()
        os.environ.update(saved_env)
        logger.handlers[:] = saved_logger[0]
        logger.setLevel(saved_logger[1])
        logger.propagate = saved_logger[2]
        cli._VERBOSE["on"] = False  # set by -v; a call that stops before the CLI's callback keeps no earlier -v
        close_renderer()
        CHECKED.clear()
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())
