// The two custom URL schemes of the web view.
//
// `touvigation-app://app/...` serves the bundled page (index.html, web/, pkg/). Not file://:
// WKWebView's fetch() does not load file: URLs, and the page fetches its wasm; module scripts
// also need a real origin. `touvigation-depth://frame/<seq>` serves the latest depth payloads
// (docs/bridge.md "Payload layout"), so megabytes a second never pass through
// evaluateJavaScript. WebKit calls both handlers on the main thread; they answer at once.

import UniformTypeIdentifiers
import WebKit

/// The last few depth payloads by frame seq (written by ARSource's callback, main thread).
final class DepthStore {
    /// 0.8 s of depth at 10 Hz: the page fetches a frame's depth as soon as the frame arrives.
    static let capacity = 8
    private var payloads: [(seq: Int, bytes: Data)] = []

    func put(seq: Int, bytes: Data) {
        payloads.append((seq, bytes))
        if payloads.count > DepthStore.capacity { payloads.removeFirst(payloads.count - DepthStore.capacity) }
    }

    func get(seq: Int) -> Data? {
        payloads.last { $0.seq == seq }?.bytes
    }

    func removeAll() {
        payloads.removeAll()
    }
}

private func respond(_ task: WKURLSchemeTask, status: Int, contentType: String, body: Data, extraHeaders: [String: String] = [:]) {
    guard let url = task.request.url else { return }
    var headers = ["Content-Type": contentType, "Content-Length": String(body.count), "Cache-Control": "no-store"]
    headers.merge(extraHeaders) { _, new in new }
    let response = HTTPURLResponse(url: url, statusCode: status, httpVersion: "HTTP/1.1", headerFields: headers)!
    task.didReceive(response)
    task.didReceive(body)
    task.didFinish()
}

final class DepthSchemeHandler: NSObject, WKURLSchemeHandler {
    private let store: DepthStore

    init(store: DepthStore) {
        self.store = store
    }

    func webView(_ webView: WKWebView, start urlSchemeTask: WKURLSchemeTask) {
        // The page's origin is touvigation-app://app, another scheme: the fetch is cross-origin.
        let cors = ["Access-Control-Allow-Origin": "*"]
        guard let url = urlSchemeTask.request.url, url.host == "frame",
              let seq = Int(url.lastPathComponent), let bytes = store.get(seq: seq)
        else {
            respond(urlSchemeTask, status: 404, contentType: "text/plain", body: Data("no such depth frame".utf8), extraHeaders: cors)
            return
        }
        respond(urlSchemeTask, status: 200, contentType: "application/octet-stream", body: bytes, extraHeaders: cors)
    }

    func webView(_ webView: WKWebView, stop urlSchemeTask: WKURLSchemeTask) {
        // Answered synchronously in start: nothing is left to cancel.
    }
}

final class AppSchemeHandler: NSObject, WKURLSchemeHandler {
    /// The bundle folder holding index.html, web/ and pkg/ (see ios/README.md).
    private let root: URL

    init(root: URL) {
        self.root = root.standardizedFileURL
    }

    func webView(_ webView: WKWebView, start urlSchemeTask: WKURLSchemeTask) {
        guard let url = urlSchemeTask.request.url, url.host == "app" else {
            respond(urlSchemeTask, status: 404, contentType: "text/plain", body: Data("not found".utf8))
            return
        }
        let relative = url.path.isEmpty || url.path == "/" ? "index.html" : String(url.path.dropFirst())
        let file = root.appendingPathComponent(relative).standardizedFileURL
        // Only files inside the bundle folder, never hidden ones.
        guard file.path.hasPrefix(root.path + "/"), !relative.split(separator: "/").contains(where: { $0.hasPrefix(".") }),
              let body = try? Data(contentsOf: file)
        else {
            respond(urlSchemeTask, status: 404, contentType: "text/plain", body: Data("not found".utf8))
            return
        }
        respond(urlSchemeTask, status: 200, contentType: AppSchemeHandler.mimeType(file), body: body)
    }

    func webView(_ webView: WKWebView, stop urlSchemeTask: WKURLSchemeTask) {}

    /// WebKit checks module scripts' and wasm's types (instantiateStreaming needs application/wasm).
    static func mimeType(_ file: URL) -> String {
        switch file.pathExtension.lowercased() {
        case "html": return "text/html; charset=utf-8"
        case "js", "mjs": return "text/javascript; charset=utf-8"
        case "css": return "text/css; charset=utf-8"
        case "json": return "application/json"
        case "wasm": return "application/wasm"
        case "svg": return "image/svg+xml"
        case "mcap": return "application/octet-stream"
        default: return UTType(filenameExtension: file.pathExtension)?.preferredMIMEType ?? "application/octet-stream"
        }
    }
}
