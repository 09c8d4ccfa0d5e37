"""python -m throw_experiments: the throw_experiments command."""
import sys

from throw_experiments.cli import main

sys.exit(main())
