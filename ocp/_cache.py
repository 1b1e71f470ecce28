"""One cache for symbolic builds that belong to one Aircraft object (trim, linearisation)."""
import functools


def per_aircraft(build):
    """Decorator: ``build(aircraft, *key)`` runs once per aircraft object and key.

    Entries are keyed by ``id(aircraft)`` and hold the aircraft itself, so a recycled id of a
    collected aircraft is never served (the identity check) and the aircraft stays alive while
    its build is cached.
    """
    cache: dict = {}

    @functools.wraps(build)
    def cached(aircraft, *key):
        entry = cache.get((id(aircraft),) + key)
        if entry is not None and entry[0] is aircraft:
            return entry[1]
        value = build(aircraft, *key)
        cache[(id(aircraft),) + key] = (aircraft, value)
        return value
    return cached
