"""The main window's menu bar, its shortcuts, and the dialogs its commands open.

:class:`MenusMixin` is part of :class:`gui.app.MainWindow`: ``_build_menus()`` runs
after the layout (it binds the review panel, pose panel, outputs and 3D view);
each Projector / Pose command opens its dialog for the selected projector, or
says on the status bar what it needs first.
"""

from __future__ import annotations

from pathlib import Path

from PyQt6.QtGui import QAction, QActionGroup, QKeySequence
from PyQt6.QtWidgets import QFileDialog, QMessageBox

from colorstation.errors import ColorstationError
from colorstation.instruments.models import MODELS
from gui.dialogs.ambient import RoomLightDialog
from gui.remote.dialog import remote_dialog

SHORTCUTS = """\
Ctrl+O open scene · Ctrl+T open trajectory · Ctrl+Shift+S save screenshot · Ctrl+Q quit
[ / ] previous / next variant · Alt+B / Alt+N / Alt+C out of gamut black / nearest / clip · Alt+L reset lightness
Ctrl+1 / Ctrl+2 / Ctrl+3 appearance / drive / ΔE heat map · G out-of-gamut marks
F fit image · 1 image 1:1 · wheel zoom · drag pan · R reset 3D view
Space play / pause trajectory · F11 projector outputs full screen · Ctrl+P test pattern"""


class MenusMixin:
    """The menus and the commands behind them."""

    def _action(self, menu, text: str, shortcut: str | None, slot, checkable=False, checked=False) -> QAction:
        action = QAction(text, self)
        if shortcut:
            action.setShortcut(QKeySequence(shortcut))
        action.setCheckable(checkable)
        action.setChecked(checked)
        action.triggered.connect(slot)
        menu.addAction(action)
        return action

    def _build_menus(self) -> None:
        bar = self.menuBar()
        file = bar.addMenu("&File")
        self._action(file, "&Open scene…", "Ctrl+O", self._open_scene_dialog)
        self._action(file, "Open &trajectory…", "Ctrl+T", self.pose_panel.open_dialog)
        self._action(file, "Save &screenshot…", "Ctrl+Shift+S", self._screenshot_dialog)
        file.addSeparator()
        self._action(file, "&Quit", "Ctrl+Q", self.close)
        review = bar.addMenu("&Review")
        self._action(review, "&Previous variant", "[", lambda: self.review.step_variant(-1))
        self._action(review, "&Next variant", "]", lambda: self.review.step_variant(+1))
        review.addSeparator()
        group = QActionGroup(self)
        for mode, key in (("black", "Alt+B"), ("nearest", "Alt+N"), ("clip", "Alt+C")):
            action = self._action(
                review,
                f"Out of gamut: {mode}",
                key,
                lambda _=False, m=mode: self.model.set_options(out_of_gamut=m),
                checkable=True,
                checked=self.model.options.out_of_gamut == mode,
            )
            group.addAction(action)
        self.model.events.options.connect(lambda o: self._check_out_of_gamut(group, o.out_of_gamut))
        self._action(
            review,
            "Reset &lightness (S_g = 1, A_g = 0)",
            "Alt+L",
            lambda: self.model.set_options(lightness_scale=1.0, lightness_offset=0.0),
        )
        view = bar.addMenu("&View")
        modes = QActionGroup(self)
        for i, (mode, text) in enumerate(
            (
                ("appearance", "&Appearance"),
                ("drive", "&Drive RGB"),
                ("heatmap", "ΔE &heat map"),
                ("indirect", "&Indirect light share"),
            )
        ):
            modes.addAction(
                self._action(
                    view,
                    text,
                    f"Ctrl+{i + 1}",
                    lambda _=False, m=mode: self.display.set_mode(m),
                    checkable=True,
                    checked=self.display.mode == mode,
                )
            )
        self.display.events.mode.connect(lambda m: modes.actions()[self.display.MODES.index(m)].setChecked(True))
        overlay = self._action(
            view,
            "Mark out-of-&gamut areas",
            "G",
            self.display.set_overlay,
            checkable=True,
            checked=self.display.overlay,
        )
        self.display.events.overlay.connect(overlay.setChecked)
        self._action(view, "&Fit image", None, self._fit_current)
        self._action(view, "&Reset 3D view", None, self.scene_view.reset_camera)
        view.addSeparator()
        self._action(view, "Tablet &remote…", None, lambda: remote_dialog(self))
        pose = bar.addMenu("&Pose")
        self._action(pose, "&Play / pause trajectory", "Space", self.pose_panel.toggle_play)
        self._action(pose, "&Suggest poses…", None, self._suggest_poses)
        projector = bar.addMenu("Pro&jector")
        self._action(projector, "&Outputs full screen", "F11", self.outputs.toggle_all)
        self._action(
            projector, "&Test pattern on all outputs", "Ctrl+P", self.outputs.set_test_pattern_all, checkable=True
        )
        self._action(projector, "&Measure LUT…", None, self._measure_lut)
        self._action(projector, "Measure &uniformity…", None, lambda: self._measure_lut("uniformity"))
        self._action(projector, "Uniformity re&port…", None, self._uniformity_report)
        self._action(projector, "&Validate ΔE…", None, self._validate)
        self._action(projector, "&Register…", None, self._register)
        self._action(projector, "Re-read room &light…", None, self._reread_room)
        help_menu = bar.addMenu("&Help")
        self._action(
            help_menu,
            "&Keyboard shortcuts",
            "F1",
            lambda: QMessageBox.information(self, "Keyboard shortcuts", SHORTCUTS),
        )

    @staticmethod
    def _check_out_of_gamut(group: QActionGroup, mode: str) -> None:
        for action in group.actions():
            action.setChecked(action.text().endswith(mode))

    def _open_scene_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open scene", "", "Scenes (*.toml);;All (*)")
        if path:
            self.open_scene(path)

    def _screenshot_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save screenshot", "colorstation.png", "PNG (*.png)")
        if path:
            self.grab().save(path)

    def _measure_lut(self, kind: str = "lut") -> None:
        """The measurement dialog (LUT or uniformity) for the selected projector, shown on its screen."""
        from gui.dialogs.measure import MeasureSetup, MeasureWindow

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the LUT is measured for its selected projector", 5000)
            return
        session = Path(scene.source).parent / f"{'uniformity' if kind == 'uniformity' else 'measure'}-{panel.name}"
        MeasureWindow(
            MeasureSetup(
                next(iter(MODELS)),
                str(session),
                grid=9,
                projector=panel.name,
                scene=str(scene.source),
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                kind=kind,
            ),
            self,
        ).show()

    def _uniformity_report(self) -> None:
        """The uniformity report (grid of cells against the centre) of a chosen uniformity file."""
        from gui.dialogs.uniformity import UniformityReportDialog

        path, _ = QFileDialog.getOpenFileName(self, "Uniformity file", "", "Uniformity (*.ti3);;All files (*)")
        if not path:
            return
        try:
            UniformityReportDialog(path, parent=self).show()
        except ColorstationError as exc:
            QMessageBox.warning(self, "Uniformity report", str(exc))

    def _validate(self) -> None:
        """The ΔE validation dialog for the current variant and the selected projector, aimed on its screen."""
        from gui.dialogs.validate import ValidateSetup, ValidateWindow, default_out

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the selected projector is validated", 5000)
            return
        variant, options = self.model.variant, self.model.options
        # what the review shows: this pose (tracked or adjusted), these solve options, this station
        ValidateWindow(
            ValidateSetup(
                str(scene.source),
                variant,
                panel.name,
                default_out(str(scene.source), variant, panel.name),
                instrument=next(iter(MODELS)),
                out_of_gamut=options.out_of_gamut,
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                pose=self.model.projectors[panel.name].pose,
                lightness=(options.lightness_scale, options.lightness_offset),
            ),
            station=self.model.station,
            parent=self,
        ).show()

    def _register(self) -> None:
        """Cross-hair registration of the selected projector on its own output (gui/dialogs/register.py)."""
        from gui.dialogs.register import RegisterWindow

        panel, scene = self._current_panel(), self.model.scene
        if panel is None or scene is None:
            self.statusBar().showMessage("open a scene first: the selected projector is registered", 5000)
            return
        try:
            window = RegisterWindow(
                scene,
                panel.name,
                self.model,
                screen=self.outputs.rows[panel.name][0].currentIndex(),
                body_pose=lambda name=panel.name: self._tracked_target(name),
                parent=self,
                scene_view=self.scene_view,
            )
        except ColorstationError as exc:
            self.model.report_error(f"cannot register: {exc}")
            return
        window.show()

    def _suggest_poses(self) -> None:
        """Where to put the selected projector (gui/dialogs/suggest.py: search, heat map, ghost frusta)."""
        from gui.dialogs.suggest import SuggestPosesDialog

        panel = self._current_panel()
        if panel is None or self.model.station is None:
            self.statusBar().showMessage("open a scene first: poses are suggested for the selected projector", 5000)
            return
        SuggestPosesDialog(self.model, panel.name, self.scene_view, parent=self).show()

    def _reread_room(self) -> None:
        """Measure the room light again (gui/dialogs/ambient.py); the review is solved under the reading."""
        if self.model.scene is None:
            self.statusBar().showMessage("open a scene first: its room light is re-read", 5000)
            return
        dialog = RoomLightDialog(self.model.scene, parent=self)
        source = self.model.scene.source
        dialog.read.connect(lambda result, tile, threshold: self.room.apply(result, tile, threshold, source))
        dialog.show()

    def _tracked_target(self, name: str):
        """The tracked target pose (scene units) of projector ``name``'s body now; None when not tracked or lost."""
        tracking, state = self.feeds.tracking, self.model.projectors.get(name)
        if tracking is None or state is None or state.tracked_body is None:
            return None
        sample = tracking.receiver.latest(state.tracked_body)
        if sample is None or tracking.receiver.is_lost(state.tracked_body):
            return None
        return tracking.mapping.target_pose(sample.body)
