"""The main window's parts: its layout and theme (``layout``), its menus and the dialogs they open (``menus``)."""
