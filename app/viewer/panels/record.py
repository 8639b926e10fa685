"""Record (in the Run tab): record the scene from now until Stop, or for N seconds, and download
it as one HTML file that replays without a server (or as viser's .viser file)."""

from __future__ import annotations

import viser

from app.live.state import EditError, check
from app.scenario.fields import FIELDS
from app.text import plain
from app.viewer.binding import Binding
from app.viewer.recorder import Recorder


class RecordPanel:
    def __init__(self, bind: Binding, recorder: Recorder):
        gui = bind.server.gui
        self.bind, self.recorder = bind, recorder
        self.length = 0.0
        """Seconds to record (0: until Stop), as last accepted."""

        def set_length(value) -> None:
            try:
                self.length = check("run", "record_seconds", value)
            except EditError:
                bind.set(self.seconds, self.length)  # the input shows what stands
                raise

        with gui.add_folder("Record", expand_by_default=False):
            self.seconds = bind.number(FIELDS["record_seconds"], 0.0, set_length)
            spec = FIELDS["record_format"]
            self.format = bind.dropdown(spec, spec.choices[0], lambda v: None)
            self.button = gui.add_button(
                "Record",
                icon=viser.Icon.PLAYER_RECORD,
                color="red",
                hint="record what the 3D view shows from now (edits included); Stop downloads it",
            )
            self.info = gui.add_markdown(
                "One HTML file that plays in any browser, no Python: for a course page."
            )

        @self.button.on_click
        def _(event) -> None:
            if recorder.recording:
                recorder.stop()
                return
            st = bind.state
            client_id = event.client.client_id if event.client is not None else None
            recorder.start(st.scenario.name, self.length, self.format.value, client_id)

    def draw(self) -> None:
        """The button and the line under it; a finished recording goes to the browser that
        asked for it."""
        done = self.recorder.frame()
        rec = self.recorder
        label = "Stop recording" if rec.recording else "Record"
        if self.button.label != label:
            self.button.label = label
            self.button.icon = viser.Icon.PLAYER_STOP if rec.recording else viser.Icon.PLAYER_RECORD
        if rec.recording:
            limit = self.length
            self.info.content = f"recording: {rec.elapsed():.0f} s" + (
                f" of {limit:g}" if limit > 0 else " (Stop to save)"
            )
        if done is not None:
            clients = self.bind.server.get_clients()
            client = clients.get(done.client_id) if done.client_id is not None else None
            size = f"{len(done.data) / 1e6:.2f} MB"
            if client is not None:
                client.send_file_download(done.name, done.data, save_immediately=True)
                self.info.content = (
                    f"recorded {done.seconds:.1f} s ({plain(done.why)}): {plain(done.name)}, {size}"
                )
            else:
                self.info.content = (
                    f"recorded {done.seconds:.1f} s ({plain(done.why)}), {size}; the browser that "
                    "asked for it has gone, so it was not sent"
                )
