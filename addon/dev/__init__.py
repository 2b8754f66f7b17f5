"""Developer tools: the extension builder, the demo job and the benchmarks.

They run from a checkout (``python -m addon build / demo / bench``) and are left out
of the extension zip: nothing an installed extension does at runtime imports them.
"""

import os

#: The checkout this package lives in (``example_blends/``, ``docs/``, ``.cache/``).
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
