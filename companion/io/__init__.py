"""Thin asyncio edges over the sans-IO protocol cores (MAVLink UDP, peer UDP)."""
