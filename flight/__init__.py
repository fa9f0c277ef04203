"""The flight stack: value types, seams, the navigation loop, configs and policies."""
