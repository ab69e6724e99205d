"""python -m plate3dof.cli ARGS"""
import sys

from . import main

sys.exit(main())
