"""No import circle in ``sim``: every module can be understood (and imported) from the ones below it."""

from __future__ import annotations

import grimp


def test_no_module_of_sim_imports_one_that_imports_it_back() -> None:
    graph = grimp.build_graph("sim")
    circles = sorted(
        {
            tuple(sorted((module, imported)))
            for module in graph.modules
            for imported in graph.find_modules_directly_imported_by(module)
            if imported.startswith("sim") and graph.chain_exists(importer=imported, imported=module)
        }
    )
    assert circles == []
