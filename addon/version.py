"""The extension's version; blender_manifest.toml carries the same (a test checks)."""

VERSION = "0.1.0"
