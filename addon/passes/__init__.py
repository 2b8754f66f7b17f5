"""Render passes for the effect chain: enable only the passes the chain needs,
render and read them back, read existing renders, write results; plus the
``render``, ``apply`` and ``passes`` CLI subcommands and frame-list helpers."""
