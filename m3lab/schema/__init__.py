"""Every config kind m3lab reads, declared once (msgspec Structs): keys, types and ranges.

`m3lab.config.load_config(path, Schema)` checks a file against its declaration: an unknown key,
a wrong type or a number out of range is one line naming the file, the line and the key. The
loaders then check what a schema cannot say (a convex footprint, an orthonormal rotation, tile
ids that exist) and build the project's own objects. `python -m m3lab.schema.docs` writes the
pages under docs/config/ from these declarations (a test checks that they are current).

Why msgspec and not pydantic v2: both refuse unknown keys and check ranges; msgspec imports and
builds these schemas in about a fifth of pydantic's time (docs/validation.md has the numbers),
and every command pays that at start-up.

The kinds, by their docs page, are listed in `m3lab.schema.kinds.KINDS`.
"""
