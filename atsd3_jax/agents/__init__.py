"""The algorithms, one subpackage each (``sd3``: the SD3 family's shipped-policy files so far)."""
