"""The classroom load test without browsers: load (start a server, drive N students, measure) and
page_client (a protocol client speaking viser's websocket protocol as a page does)."""
