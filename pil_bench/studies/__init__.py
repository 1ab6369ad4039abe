"""Studies flown on the bench: each a package of its own that plans flights, judges what they
show into data and renders that data. The bench never imports a study; only the command-line
entry points do (pil_bench.cli)."""
