import pytest

from engine.cache import cache_key


def test_key_is_short_hex_and_deterministic():
    key = cache_key({"region": "ES", "n": 3}, "baseline", "realistic", 1024, 768, "jpeg", 85, "0.1.0")
    assert len(key) == 32 and int(key, 16) >= 0
    assert key == cache_key({"n": 3, "region": "ES"}, "baseline", "realistic", 1024, 768, "jpeg", 85, "0.1.0")


def test_dicts_are_canonical_at_any_depth():
    assert cache_key({"a": {"x": 1, "y": [1, 2]}, "b": 2}) == cache_key({"b": 2, "a": {"y": [1, 2], "x": 1}})
    assert cache_key([1, 2]) != cache_key([2, 1])  # list order is meaning


@pytest.mark.parametrize("a, b", [
    (("ab", "c"), ("a", "bc")),        # parts are length-prefixed
    ((1,), ("1",)),                     # and typed
    ((1,), (1.0,)),
    ((1,), (True,)),
    (("x",), (b"x",)),
    ((None,), ("",)),
    (("a",), ("a", "")),
    (({"a": 1},), ('{"a":1}',)),
    ((0.1,), (0.1000000001,)),
])
def test_different_inputs_give_different_keys(a, b):
    assert cache_key(*a) != cache_key(*b)


def test_every_part_counts():
    base = [{"seed": 1}, "baseline", "realistic", {"yaw": 10.0}, 800, 600, "jpeg", 90, "g1", "r1"]
    keys = {cache_key(*base)}
    for i in range(len(base)):
        changed = list(base)
        changed[i] = {"seed": 2} if i == 0 else {"yaw": 11.0} if i == 3 else (
            changed[i] + 1 if isinstance(changed[i], int) else changed[i] + "'")
        keys.add(cache_key(*changed))
    assert len(keys) == len(base) + 1


def test_unsupported_parts_are_refused():
    with pytest.raises(TypeError):
        cache_key({1, 2})
    with pytest.raises(TypeError):
        cache_key({"a": object()})
