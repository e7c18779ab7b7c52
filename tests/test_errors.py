"""One exception hierarchy: every project error lives in prepare.errors and registers itself."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import prepare
from prepare import errors
from prepare.errors import ERROR_TYPES, BadRequest, PrepareError, error_from_dict


def _all_subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _all_subclasses(sub)


def test_every_project_error_is_defined_in_errors_and_registered():
    for info in pkgutil.walk_packages(prepare.__path__, "prepare."):
        if not info.name.endswith("__main__"):  # that one runs the CLI
            importlib.import_module(info.name)  # so that every subclass anywhere is defined
    found = list(_all_subclasses(PrepareError))
    assert len(found) >= 20
    for cls in found:
        assert cls.__module__ == "prepare.errors", f"{cls.__name__} lives in {cls.__module__}"
        assert ERROR_TYPES[cls.code] is cls
        assert cls.__doc__ or cls.__name__ in errors.__doc__, cls.__name__


@pytest.mark.parametrize("code", sorted(ERROR_TYPES))
def test_a_stored_error_comes_back_as_its_own_class(code):
    cls = ERROR_TYPES[code]
    err = cls("something is off", value=3)
    back = error_from_dict(err.to_dict())
    assert type(back) is cls
    assert back.message == "something is off" and back.detail == {"value": 3}


def test_the_registry_refuses_a_class_without_its_own_code_or_with_a_taken_one():
    before = dict(ERROR_TYPES)
    with pytest.raises(TypeError, match="must set a code"):
        type("NoCode", (BadRequest,), {})
    with pytest.raises(TypeError, match="'not_found'"):
        type("Taken", (BadRequest,), {"code": "not_found"})
    assert ERROR_TYPES == before


def test_the_predictor_error_is_still_a_value_error():
    assert issubclass(errors.PredictorError, ValueError)
    assert errors.PredictorError("x").http_status == 400
