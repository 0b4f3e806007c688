"""The browser console (viser): panels, the live image and its overlays, replay; it reads one
engine snapshot per tick and changes the engine only through commands."""
