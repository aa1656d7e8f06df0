"""The project's TOML data files (parameters of the tools, targets, rules): one reader whose errors
name the file and the missing key or the bad value, as the owning module's typed error."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Callable, TypeVar

T = TypeVar("T")


def load_toml(path: Path | str, build: Callable[[dict[str, Any]], T], error: type[Exception]) -> T:
    """build(the parsed file); a KeyError raises error('<path>: missing key ...'), a TypeError or
    ValueError error('<path>: bad value (...)')."""
    d = tomllib.loads(Path(path).read_text())
    try:
        return build(d)
    except KeyError as e:
        raise error(f"{path}: missing key {e.args[0]!r}") from None
    except (TypeError, ValueError) as e:
        raise error(f"{path}: bad value ({e})") from None
