"""The page's type sizes (no viser here): readable from a classroom's back row at 1600 x 900 by default
(no text under 14 px; viser's theme draws 12.95 px text, 11 px buttons and 8.9 px slider labels), larger in
presentation mode (no text under 16 px); hover hints beside the main panel, never over its status line. Each is
a <style> block in an HTML element of the panel, in force while that element is shown."""

# the elements that carry text in viser's panel (Mantine 7) and the uPlot charts' DOM parts
_TEXT = (".mantine-Button-label, .mantine-Input-input, .mantine-InputWrapper-label, .mantine-Tabs-tabLabel, "
         ".mantine-Text-root, .mantine-TypographyStylesProvider-root, .mantine-Slider-markLabel, "
         ".mantine-Slider-label, .mantine-Tooltip-tooltip, .mantine-Notification-title, "
         ".mantine-Notification-description, .mantine-Accordion-label, .mantine-Combobox-option, "
         ".mantine-SegmentedControl-label, .mantine-Badge-label, .mantine-Code-root, label, p, li, td, th, "
         "code, [role=tab], [role=tab] *, .u-legend, .u-legend th, .u-legend td, .u-title")


def _css(px: int, title: int, scale: dict[str, int], extra: str = "") -> str:
    sizes = " ".join(f"--mantine-font-size-{k}: {v}px;" for k, v in scale.items())
    return (f"<style>\n:root {{ {sizes} }}\n{_TEXT} {{ font-size: {px}px !important; }}\n"
            f".u-title {{ font-size: {title}px !important; }}\n{extra}</style>")


# presentation mode: the 9 tabs in two rows of a 470 px panel (with icons and wide padding they took three)
# (viser 1.1.1's tabs: div[role=tab][data-dock-tab], the icon in its first child, inline styles)
_TABS_COMPACT = ("[role=tab][data-dock-tab] > div:first-child { display: none !important; }\n"
                 "[role=tab][data-dock-tab] { padding: 0 0.5em !important; }\n")


# Hover hints (Mantine tooltips, portalled to the body) open above their control: over the status line for the
# run's controls. Set beside the main panel instead, right edge at the panel's left (CSS anchor positioning;
# Chromium 125+, Safari 26; elsewhere @supports keeps Mantine's own placement). The main panel is the floating
# one without the wide view's "Plots at a glance" tab; the hint keeps Mantine's height (top placement).
_HINTS_BESIDE = ("@supports (anchor-name: --a) {\n"
                 "[data-testid=floating-panel]:not(:has([title^=\"Plots at a glance\"])) "
                 "{ anchor-name: --fd-main-panel; }\n"
                 ".mantine-Tooltip-tooltip { position-anchor: --fd-main-panel; left: auto !important; "
                 "right: calc(anchor(left) + 8px) !important; }\n}\n")


READABLE_CSS = _css(14, 15, {"xs": 14, "sm": 14, "md": 16, "lg": 18, "xl": 21}, _HINTS_BESIDE)
PRESENTATION_CSS = _css(17, 18, {"xs": 16, "sm": 17, "md": 19, "lg": 22, "xl": 26}, _TABS_COMPACT)
