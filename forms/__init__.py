"""UFL forms: the shell's energy and stresses, and one small term per load or effect.

A scene's residual is the sum of the terms it declares (``residual``); a
term that is not declared is never built, compiled or assembled.
"""

from forms.context import FormContext, residual

__all__ = ["FormContext", "residual"]
