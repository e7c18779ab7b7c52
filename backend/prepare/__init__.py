"""PrePARE Annotator: legged-robot logs -> confirmed slip labels -> a slip predictor.

The pipeline, one subpackage a stage: ``ingest -> detect -> review/replay ->
train -> models -> stats``, with :mod:`prepare.robot` beneath them and
:mod:`prepare.api` / :mod:`prepare.cli` as thin shells over the stages.
"""

from prepare.errors import PrepareError
from prepare.settings import Settings

__version__ = "0.1.0"
__all__ = ["PrepareError", "Settings", "__version__"]
