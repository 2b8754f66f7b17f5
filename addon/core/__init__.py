"""The numpy core of RTFX: every effect of the talk as a fast path and an exact
reference. Pure numpy; it never imports bpy (a test makes sure)."""
