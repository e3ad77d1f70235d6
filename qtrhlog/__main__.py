"""``python -m qtrhlog`` runs the command-line interface."""

from qtrhlog.cli.app import main

# Guarded: multiprocessing's spawn/forkserver workers re-import the parent's __main__ module (as
# __mp_main__); unguarded, each worker of `python -m qtrhlog report --workers N` would re-run the CLI.
if __name__ == "__main__":
    raise SystemExit(main())
