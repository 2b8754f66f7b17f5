"""Small utilities the other packages share: atomic writes and Blender session facts."""
