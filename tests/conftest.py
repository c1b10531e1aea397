"""The quick tests run first, the slow ones (subprocesses, studies) after them, so a broken
contract shows within the first minutes of ``pytest``."""


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)  # a stable sort
