"""The figure script writes every PNG, valid and non-trivial, with the Agg backend."""

from __future__ import annotations

import struct

import matplotlib

from lipgym import figures

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED = {
    "fig4_bounded_family.png",
    "fig5_final_value.png",
    "fig6_compensation.png",
    "fig9_design.png",
    "preview_vs_bounded.png",
}


def test_figures_main_writes_valid_pngs(tmp_path, capsys):
    out = tmp_path / "figs"  # does not exist yet: main must create it
    written = figures.main(["--out", str(out), "--dpi", "60"])
    assert matplotlib.get_backend().lower() == "agg"
    assert {p.name for p in written} == EXPECTED == set(figures.FIGURES)
    assert {p.name for p in out.iterdir()} == EXPECTED
    for path in written:
        data = path.read_bytes()
        assert data[:8] == PNG_SIGNATURE, path.name
        assert data[12:16] == b"IHDR", path.name
        width, height = struct.unpack(">II", data[16:24])
        assert width >= 300 and height >= 200, (path.name, width, height)
        assert len(data) > 10_000, (path.name, len(data))
        assert data.endswith(b"IEND\xaeB`\x82"), path.name
    printed = capsys.readouterr().out
    for tag in ("[fig4]", "[fig5]", "[fig6]", "[fig9]", "[preview]"):
        assert tag in printed
