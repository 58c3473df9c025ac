"""A local HTTP server answering the Hugging Face hub's file endpoints (HEAD/GET .../resolve/REV/FILE)."""

import hashlib, threading, http.server, re
class Hub:
    """Serves ``files[(repo_id, filename)]``; ``alter`` and ``drop`` sets make it misbehave per file."""

    def __init__(self, files, commit="a"*40):
        self.files = files; self.commit = commit; self.requests = []; self.alter = set(); self.drop = set()
        hub = self
        class H(http.server.BaseHTTPRequestHandler):
            def log_message(self, *a): pass
            def _route(self, head):
                hub.requests.append((self.command, self.path))
                m = re.match(r"^/(?:models/)?(.+?)/resolve/([^/]+)/(.+)$", self.path.split("?")[0])
                if not m or (m.group(1), m.group(3)) not in hub.files:
                    self.send_response(404); self.send_header("X-Error-Code", "EntryNotFound"); self.send_header("Content-Length", "0"); self.end_headers(); return
                key = (m.group(1), m.group(3)); data = hub.files[key]
                if key in hub.drop and not head:
                    self.send_response(200); self.send_header("Content-Length", str(len(data))); self.end_headers()
                    self.wfile.write(data[: len(data)//3]); self.wfile.flush(); self.connection.close(); return
                body = data if key not in hub.alter else data[:-1] + bytes([data[-1] ^ 1])
                self.send_response(200)
                self.send_header("X-Repo-Commit", hub.commit)
                self.send_header("ETag", '"%s"' % hashlib.sha256(body).hexdigest())
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                if not head: self.wfile.write(body)
            def do_HEAD(self): self._route(True)
            def do_GET(self): self._route(False)
        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.url = "http://127.0.0.1:%d" % self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def resolve_requests(self):
        return [r for r in self.requests if "/resolve/" in r[1]]

    def close(self):
        self.server.shutdown()
        self.server.server_close()
