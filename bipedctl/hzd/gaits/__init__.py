"""Designed HZD gaits shipped with bipedctl (data: one TOML per robot, docs/hzd.md)."""
