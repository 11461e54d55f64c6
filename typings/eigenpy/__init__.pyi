# eigenpy is a compiled extension that ships no type information; pyright reads every name of it as
# Any (the package's own code is checked, the extension's signatures are not).
from typing import Any

def __getattr__(name: str) -> Any: ...
