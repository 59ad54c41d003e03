"""Fixtures of the unit tests."""

from collections.abc import Iterator

import pytest


@pytest.fixture(scope="module")
def stubbed() -> Iterator[None]:
    """The command-line fuzzer's inputs on disk and every command's work stubbed, for one test module."""
    from fuzz_cli_harness import stubbed_work

    yield from stubbed_work()
