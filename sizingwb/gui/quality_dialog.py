"""Quality report dialog of a SizingMesh.

Shows the summary figures, three histograms (minimum angle, gamma, size
conformance = edge length / target size), a table of the worst triangles
(index, minimum angle, gamma) and a check box that colours the mesh by gamma
(its view property ``ColorBy`` = Gamma: every triangle coloured by its
gamma; unchecked, the colouring it had before).

Minimum angle and gamma are measured here on the object's ``Mesh`` (so the
table's triangle indices are the mesh's facet indices, also after a
reload); size conformance needs the sizing function and comes from the
stored quality report (``Proxy.report``).  Histograms are drawn with
matplotlib's Agg backend into a PNG shown in a QLabel, or listed as text
where matplotlib is missing.
"""

import io

import numpy as np
import FreeCAD
from PySide import QtCore, QtGui

from ..core.quality import min_max_angles
from .viewproviders import facet_gamma

__all__ = ["QualityDialog", "measure", "histogram_png", "N_WORST"]

N_WORST = 15


def measure(obj):
    """Per-triangle figures of a SizingMesh object's Mesh: dict with
    ``min_angle`` (degrees), ``gamma``, ``worst`` (facet indices, worst
    gamma first), and ``size_hist`` ((counts, edges) or None) from the
    stored report."""
    pts, tri, gamma = facet_gamma(obj.Mesh)
    mn = min_max_angles(pts, tri)[0] if len(tri) else np.zeros(0)
    mn = np.nan_to_num(np.asarray(mn, dtype=float), nan=0.0)
    order = np.lexsort((mn, gamma))[:N_WORST]
    report = getattr(getattr(obj, "Proxy", None), "report", None) or {}
    size_hist = report.get("hist_size_ratio")
    return {"points": pts, "triangles": tri, "min_angle": mn, "gamma": gamma,
            "worst": [int(i) for i in order],
            "size_hist": size_hist, "frac_size_ok": report.get("frac_size_ok")}


def histogram_png(m, width=7.5, height=2.4, dpi=90):
    """PNG bytes of the three histograms, or None without matplotlib."""
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return None
    del matplotlib
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    panels = [("Minimum angle [\u00b0]", np.histogram(m["min_angle"], 12, (0.0, 60.0)), 20.0),
              ("Gamma (2 r_in / R_circ)", np.histogram(m["gamma"], 10, (0.0, 1.0)), None)]
    if m["size_hist"]:
        counts, edges = m["size_hist"]
        panels.append(("Edge length / target", (np.asarray(counts), np.asarray(edges)),
                       (0.7, 1.4)))
    for k, (title, (counts, edges), mark) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1)
        edges = np.asarray(edges, dtype=float)
        ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge",
               color="#3b528b", edgecolor="white")
        for x in np.atleast_1d(mark if mark is not None else []):
            ax.axvline(x, color="#d62728", lw=1)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


class QualityDialog(QtGui.QDialog):
    """Non-modal dialog with the quality report of one SizingMesh object.

    ``table`` (QTableWidget of the worst triangles), ``gamma_box`` (the
    display-mode check box), ``histograms`` (QLabel), ``figures`` (measure())."""

    def __init__(self, obj, parent=None):
        super().__init__(parent)
        self.obj = obj
        self.setObjectName("SizingQualityDialog")
        self.setWindowTitle("Mesh quality: %s" % obj.Label)
        self.figures = measure(obj)
        self._mode_before = None
        layout = QtGui.QVBoxLayout(self)
        layout.addWidget(QtGui.QLabel(self._summary()))
        self.histograms = QtGui.QLabel()
        self.histograms.setObjectName("SizingHistograms")
        png = histogram_png(self.figures)
        if png is not None:
            pix = QtGui.QPixmap()
            pix.loadFromData(png, "PNG")
            self.histograms.setPixmap(pix)
        else:
            self.histograms.setText(self._histogram_text())
        layout.addWidget(self.histograms)
        layout.addWidget(QtGui.QLabel("Worst triangles (lowest gamma first):"))
        self.table = self._worst_table()
        layout.addWidget(self.table)
        self.gamma_box = QtGui.QCheckBox("Colour the mesh by gamma (red 0, yellow 0.5, green 1)")
        self.gamma_box.setObjectName("SizingColorByGamma")
        vobj = getattr(obj, "ViewObject", None)
        has = vobj is not None and "ColorBy" in vobj.PropertiesList
        self.gamma_box.setChecked(has and vobj.ColorBy == "Gamma")
        self.gamma_box.setEnabled(has)
        self.gamma_box.toggled.connect(self.color_by_gamma)
        layout.addWidget(self.gamma_box)
        buttons = QtGui.QDialogButtonBox(QtGui.QDialogButtonBox.Close)
        buttons.rejected.connect(self.close)
        layout.addWidget(buttons)
        self.resize(720, 640)

    def _summary(self):
        o, f = self.obj, self.figures
        n = len(f["triangles"])
        mn, g = f["min_angle"], f["gamma"]
        lines = ["%d triangles, %d nodes, watertight: %s"
                 % (n, len(f["points"]), "yes" if getattr(o, "Watertight", False) else "no")]
        if n:
            lines.append("minimum angle %.1f\u00b0 (%.1f %% of triangles \u2265 20\u00b0); "
                         "gamma min %.3f, mean %.3f"
                         % (mn.min(), 100.0 * np.mean(mn >= 20.0), g.min(), g.mean()))
        if f["frac_size_ok"] is not None:
            lines.append("%.1f %% of edges within [0.7, 1.4] of the target size"
                         % (100.0 * float(f["frac_size_ok"])))
        else:
            lines.append("size conformance: not available (remesh to measure it)")
        return "\n".join(lines)

    def _histogram_text(self):
        f = self.figures
        out = []
        for title, values, rng, bins in (("minimum angle", f["min_angle"], (0, 60), 12),
                                         ("gamma", f["gamma"], (0, 1), 10)):
            c, e = np.histogram(values, bins, rng)
            out.append(title + ": " + ", ".join("%g-%g: %d" % (a, b, k)
                                                for a, b, k in zip(e[:-1], e[1:], c)))
        return "\n".join(out)

    def _worst_table(self):
        f = self.figures
        table = QtGui.QTableWidget(len(f["worst"]), 3)
        table.setObjectName("SizingWorstTriangles")
        table.setHorizontalHeaderLabels(["Triangle", "Min. angle [\u00b0]", "Gamma"])
        for r, i in enumerate(f["worst"]):
            for c, text in enumerate((str(i), "%.2f" % f["min_angle"][i],
                                      "%.4f" % f["gamma"][i])):
                item = QtGui.QTableWidgetItem(text)
                item.setFlags(item.flags() & ~QtCore.Qt.ItemIsEditable)
                table.setItem(r, c, item)
        table.horizontalHeader().setStretchLastSection(True)
        return table

    def color_by_gamma(self, on=True):
        """Colour the mesh by gamma (``ColorBy`` = Gamma), or give it back
        the colouring it had before."""
        vobj = getattr(self.obj, "ViewObject", None)
        if vobj is None or "ColorBy" not in vobj.PropertiesList:
            return
        try:
            if on:
                if vobj.ColorBy != "Gamma":
                    self._mode_before = vobj.ColorBy
                vobj.ColorBy = "Gamma"
            else:
                vobj.ColorBy = self._mode_before or "None"
        except Exception as exc:
            FreeCAD.Console.PrintError("sizingwb: cannot colour by gamma: %s\n" % exc)
