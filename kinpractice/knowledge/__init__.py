"""The persistent knowledge database of example movements (M_i, q_i).

Teaching fills it, practice grows it (structured-exploration paper, section III-B), roll-out
collection feeds the autoencoder study (autoencoder paper); the generalizers read
``queries(task)`` / ``parameters(task)`` from it. One SQLite file, each
movement committed atomically; export/import as npz + JSON. No pickle.
"""

from kinpractice.knowledge._database import (
    FORMAT,
    SCHEMA_VERSION,
    KnowledgeBase,
    KnowledgeBaseError,
)
from kinpractice.knowledge._layouts import dmp_from_movement, dmp_layout
from kinpractice.knowledge._exchange import EXPORT_FORMAT, export_database, import_database
from kinpractice.knowledge._movement import SOURCES, Movement

__all__ = [
    "EXPORT_FORMAT",
    "FORMAT",
    "SCHEMA_VERSION",
    "SOURCES",
    "KnowledgeBase",
    "KnowledgeBaseError",
    "Movement",
    "dmp_from_movement",
    "dmp_layout",
    "export_database",
    "import_database",
]
