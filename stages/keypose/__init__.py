"""Stage ``keypose``: Table I's three key poses made consistent with fixed, flat feet (``keypose.mcap``)."""
