"""The scene's effect chain (its properties), its panel and the scene camera's values."""
