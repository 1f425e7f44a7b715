"""Fig. 2 is drawn by a command, and the file it writes is a real PNG."""

from __future__ import annotations

from problems.monitoring.figure2 import main


def test_figure2_command_writes_a_png(tmp_path, capsys) -> None:
    out = tmp_path / "fig2.png"
    assert main(["--out", str(out)]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert not list(tmp_path.glob("*.tmp.png"))  # written beside, then renamed
    text = capsys.readouterr().out
    assert "T_rec 368.4 s" in text and "optimized (28)" in text
