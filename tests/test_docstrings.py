"""The examples in the public docstrings run and give what they show."""

from __future__ import annotations

import doctest

import pytest

import wamopt.deformation.deformer


@pytest.mark.parametrize("module", [wamopt.deformation.deformer])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0
