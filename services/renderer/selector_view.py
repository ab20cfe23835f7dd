"""What the live view says about the scene selector: its state and the dwell's progress, from the
``scene`` message's object ``selector`` (docs/affordances.md, "Changing the scene by moving").

Pure: ``selector_summary(scene_body)`` returns ``None`` when the scene has no selector, else
``{scene, state, progress (0..1), summon_progress (0..1), choice (the scene under a hand or None),
buttons: [scene names], open_left_s, text}``; ``text`` is the line the page shows.
"""
from __future__ import annotations


def _number(values: dict, key: str) -> float:
    try:
        return min(1e6, max(-1e6, float(values.get(key, 0.0))))
    except (TypeError, ValueError):
        return 0.0


def selector_summary(scene: dict | None) -> dict | None:
    """The selector's state for the page (None without one; a malformed entry gives None too)."""
    objects = (scene or {}).get("objects") if isinstance(scene, dict) else None
    sel = objects.get("selector") if isinstance(objects, dict) else None
    if not isinstance(sel, dict) or sel.get("kind") != "selector":
        return None
    values = sel.get("values") if isinstance(sel.get("values"), dict) else {}
    parts = sel.get("parts") if isinstance(sel.get("parts"), list) else []
    buttons = [str(p["name"])[len("button:"):] for p in parts
               if isinstance(p, dict) and str(p.get("name", "")).startswith("button:")]
    state = str(sel.get("state", "hidden"))
    progress, summon = _number(values, "progress"), _number(values, "summon_progress")
    choice_index = int(_number(values, "choice"))
    choice = buttons[choice_index] if 0 <= choice_index < len(buttons) else None
    here = str(scene.get("name", ""))
    if state == "summoning":
        text = f"both hands up: the scene shelf opens at 100 % ({summon:.0%})"
    elif state == "pressing" and choice:
        text = f"switching to {choice}: {progress:.0%} (keep the hand still on the button)"
    elif state in ("open", "pressing"):
        text = (f"choose a scene: rest a hand on a button ({', '.join(b for b in buttons if b != here)}); "
                f"closes in {_number(values, 'open_left_s'):.0f} s")
    else:
        text = f"scene {here} · raise both hands above your head for a second to change it"
    return {"scene": here, "state": state, "progress": progress, "summon_progress": summon,
            "choice": choice, "buttons": buttons, "open_left_s": _number(values, "open_left_s"), "text": text}
