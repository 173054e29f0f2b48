"""Thin entry point (rl-zoo3 style): ``python train.py <subcommand> ...``; see ``agents/cli.py``."""

from agents.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
