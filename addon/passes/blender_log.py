"""What Blender's image readers report about damaged files.

Blender's readers (OpenEXR, libpng, libjpeg through OpenImageIO) log a decode
error on the process's stderr and hand back an image anyway, partly black or
grey: ``bpy`` raises nothing and the image looks valid. The log is the only
report there is, so :func:`decode_errors` captures file descriptor 2 while a file
is read and picks out the lines that report damage.
"""

import contextlib
import os
import re
import sys
import tempfile

#: Lines Blender's image readers log for damaged data.
DECODE_ERROR = re.compile(
    r"EXR_ERR_\w+|Unable to decompress|decode error|image\.openexr\s*\|\s*ERROR|"
    r"Corrupt JPEG data|Premature end of JPEG|libpng error|OpenImageIO read failed",
    re.IGNORECASE)


@contextlib.contextmanager
def decode_errors():
    """Capture what is written to the process's stderr (file descriptor 2) inside
    the block; yields a list that holds, afterwards, the lines that report a decode
    error. The captured text is written on to stderr as it was."""
    found = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 2)
        try:
            yield found
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            log.seek(0)
            text = log.read().decode("utf-8", "replace")
            if text:
                sys.stderr.write(text)
                sys.stderr.flush()
            found += [line.strip() for line in text.splitlines() if DECODE_ERROR.search(line)]
