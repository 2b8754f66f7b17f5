"""``python -m addon ...`` from a checkout (with the pip bpy module) runs the CLI."""

import sys

from .cli import main

sys.exit(main())
