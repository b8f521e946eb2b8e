"""The robot and cell profiles shipped with planecal.

This folder is installed as the data package ``planecal_profiles`` (see
``pyproject.toml``); `planecal_core.profile_search` finds its profiles by
name, so an installed ``planecal`` has them in any folder.
"""
