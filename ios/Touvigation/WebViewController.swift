// The native shell: a WKWebView showing the bundled page, the `touvigation` script-message
// handler (page -> native), `evaluateJavaScript` (native -> page), and the sensor and voice
// sources wired to them (docs/bridge.md). The page runs the engine; this side only captures,
// speaks, vibrates and saves.

import ARKit
import CoreHaptics
import os
import Speech
import UIKit
import WebKit

final class WebViewController: UIViewController, WKScriptMessageHandler, WKNavigationDelegate {
    private var webView: WKWebView!
    private let depthStore = DepthStore()
    private let ar = ARSource()
    private let hands = HandPoseSource()
    /// The user's own Core ML detector, if one was added as `ObjectDetector.mlmodel` (Detector.swift).
    private let detector = ObjectDetector.bundled(named: "ObjectDetector")
    private let pedometer = PedometerSource()
    private let speech = SpeechIO()
    private let haptics = Haptics()
    private let recordings = RecordingWriter()
    private let log = Logger(subsystem: "org.touvigation.app", category: "bridge")

    /// The page said hello with our protocol version: it may drive the sensors.
    private var pageCompatible = false
    /// Sensors run and data flows to the page.
    private var sessionRunning = false
    /// Paused because the app left the foreground; resumed when it comes back.
    private var pausedForBackground = false
    private var lastBadMessageReport_s: TimeInterval = -.infinity

    private var appVersion: String {
        let info = Bundle.main.infoDictionary
        let short = info?["CFBundleShortVersionString"] as? String ?? "0"
        let build = info?["CFBundleVersion"] as? String ?? "0"
        return "\(short) (\(build))"
    }

    private var capabilities: Capabilities {
        let speechAuthorization = SFSpeechRecognizer.authorizationStatus()
        return Capabilities(
            depthUrl: ARSource.isSupported,
            base64: true,
            detector: detector != nil,
            handPose: true,
            pedometer: PedometerSource.isAvailable,
            speechRecognition: speechAuthorization != .denied && speechAuthorization != .restricted,
            speechSynthesis: true,
            haptics: CHHapticEngine.capabilitiesForHardware().supportsHaptics
        )
    }

    // MARK: View

    override func loadView() {
        let config = WKWebViewConfiguration()
        // The page's Web Speech fallback may speak without a tap first (DESIGN.md section 4).
        config.mediaTypesRequiringUserActionForPlayback = []
        config.allowsInlineMediaPlayback = true
        let root = Bundle.main.resourceURL!.appendingPathComponent("web-app", isDirectory: true)
        config.setURLSchemeHandler(AppSchemeHandler(root: root), forURLScheme: BridgeProtocol.appScheme)
        config.setURLSchemeHandler(DepthSchemeHandler(store: depthStore), forURLScheme: BridgeProtocol.depthScheme)
        // The content controller keeps its handlers strongly: a weak proxy avoids a retain cycle.
        config.userContentController.add(WeakMessageHandler(self), name: BridgeProtocol.handlerName)
        webView = WKWebView(frame: .zero, configuration: config)
        webView.navigationDelegate = self
        #if DEBUG
        webView.isInspectable = true // Safari's Web Inspector, for development builds only
        #endif
        view = webView
    }

    override func viewDidLoad() {
        super.viewDidLoad()
        wireSources()
        observeLifecycle()
        webView.load(URLRequest(url: BridgeProtocol.appURL))
    }

    private func wireSources() {
        ar.onFrame = { [weak self] frame, payload in
            guard let self else { return }
            // Stored before the message goes out, so the page's fetch always finds it.
            if let payload { self.depthStore.put(seq: frame.seq, bytes: payload.joined) }
            self.sendData(frame)
        }
        ar.onImage = { [weak self] image, timestamp_s in
            guard let self, self.sessionRunning else { return }
            self.hands.process(image, frameTimestamp_s: timestamp_s)
            self.detector?.process(image, frameTimestamp_s: timestamp_s)
        }
        ar.onInterruption = { [weak self] interrupted in
            self?.sendData(SessionStateMessage(hostTimeS: hostNowS(), state: interrupted ? "paused" : "running", reason: interrupted ? "ar_interrupted" : "resumed"))
        }
        ar.onFailure = { [weak self] error in self?.arFailed(error) }
        hands.onHandPose = { [weak self] in self?.sendData($0) }
        detector?.onDetections = { [weak self] in self?.sendData($0) }
        pedometer.onSteps = { [weak self] in self?.sendData($0) }
        speech.onResult = { [weak self] in self?.sendData($0) }
        speech.onState = { [weak self] in self?.sendData($0) }
    }

    private func observeLifecycle() {
        let center = NotificationCenter.default
        center.addObserver(forName: UIApplication.willResignActiveNotification, object: nil, queue: .main) { [weak self] _ in
            self?.pauseForBackground(reason: "backgrounded")
        }
        // Only posted with a passcode set; then it says why the app went inactive.
        center.addObserver(forName: UIApplication.protectedDataWillBecomeUnavailableNotification, object: nil, queue: .main) { [weak self] _ in
            self?.pauseForBackground(reason: "screen_locked")
        }
        center.addObserver(forName: UIApplication.didBecomeActiveNotification, object: nil, queue: .main) { [weak self] _ in
            self?.resumeFromBackground()
        }
        center.addObserver(forName: UIAccessibility.voiceOverStatusDidChangeNotification, object: nil, queue: .main) { [weak self] _ in
            guard let self, self.pageCompatible else { return }
            self.send(AccessibilityMessage(voiceoverRunning: UIAccessibility.isVoiceOverRunning))
        }
    }

    // MARK: Page -> native

    func userContentController(_ controller: WKUserContentController, didReceive message: WKScriptMessage) {
        // Only our own page may drive the camera and the microphone.
        guard message.frameInfo.isMainFrame, message.frameInfo.securityOrigin.protocol == BridgeProtocol.appScheme else { return }
        let decoded: PageMessage
        do {
            decoded = try PageMessage.decode(message.body)
        } catch {
            reportBadMessage(error)
            return
        }
        switch decoded {
        case .hello(let hello):
            pageHello(hello)
        case .error(let error):
            log.error("page error \(error.code, privacy: .public): \(error.message, privacy: .public)")
            if error.code == "version_mismatch" { showBlockingMessage(BridgeProtocol.mismatchMessage) }
        default:
            guard pageCompatible else {
                log.notice("a page message before a compatible hello was ignored")
                return
            }
            handle(decoded)
        }
    }

    private func handle(_ message: PageMessage) {
        switch message {
        case .session(let request): session(request.action)
        case .speak(let request): speech.speak(request)
        case .stopSpeaking: speech.stopSpeaking()
        case .haptic(let request): haptics.play(request.pattern)
        case .startRecognition(let request): speech.startRecognition(language: request.language)
        case .stopRecognition: speech.stopRecognition()
        case .depthTransport(let request): ar.transport = DepthTransport(base64: request.transport == .base64, format: request.format)
        case .saveRecording(let chunk): save(chunk)
        case .log(let line): log.log(level: Self.logType(line.level), "page: \(line.message)")
        case .hello, .error: break // handled before
        }
    }

    private func pageHello(_ hello: PageHello) {
        // A (re)loaded page starts a new session: the session-time origin is the answer below.
        // Nothing may reach the page before that answer, not even the state of stopping.
        pageCompatible = false
        stopSensors()
        depthStore.removeAll()
        let check = BridgeProtocol.check(pageVersion: hello.protocolVersion)
        pageCompatible = check == .compatible
        // Answered even on a mismatch, so the page can tell its user too.
        send(HelloMessage(hostVersion: appVersion, hostTimeS: hostNowS(), capabilities: capabilities, voiceoverRunning: UIAccessibility.isVoiceOverRunning))
        if case .mismatch(let page, let host) = check {
            log.error("the page speaks bridge protocol \(page), this app \(host)")
            showBlockingMessage(BridgeProtocol.mismatchMessage)
        }
    }

    private func session(_ action: SessionRequest.Action) {
        switch action {
        case .start:
            do {
                try SpeechIO.configureAudioSession()
            } catch {
                log.error("audio session: \(error.localizedDescription, privacy: .public)")
            }
            do {
                try ar.start()
            } catch let error as ARSourceError {
                send(ErrorMessage(code: "lidar_unavailable", message: error.message, fatal: true))
                return
            } catch {
                arFailed(error)
                return
            }
            sessionRunning = true
            // The phone rides on the chest: the screen must not lock mid-walk.
            UIApplication.shared.isIdleTimerDisabled = true
            sendData(SessionStateMessage(hostTimeS: hostNowS(), state: "running", reason: "started"))
            pedometer.start()
        case .pause:
            ar.pause()
            sendData(SessionStateMessage(hostTimeS: hostNowS(), state: "paused", reason: "requested"))
        case .resume:
            ar.resume()
            sendData(SessionStateMessage(hostTimeS: hostNowS(), state: "running", reason: "requested"))
        case .stop:
            let wasRunning = sessionRunning
            stopSensors()
            if wasRunning { send(SessionStateMessage(hostTimeS: hostNowS(), state: "stopped", reason: "requested")) }
        }
    }

    private func stopSensors() {
        ar.stop()
        pedometer.stop()
        speech.stopRecognition()
        speech.stopSpeaking()
        sessionRunning = false
        pausedForBackground = false
        UIApplication.shared.isIdleTimerDisabled = false
    }

    private func pauseForBackground(reason: String) {
        guard sessionRunning else { return }
        if !pausedForBackground { ar.pause() }
        pausedForBackground = true
        // Web content is suspended soon after: this may only arrive when the app is back.
        sendData(SessionStateMessage(hostTimeS: hostNowS(), state: "paused", reason: reason))
    }

    private func resumeFromBackground() {
        guard sessionRunning, pausedForBackground else { return }
        pausedForBackground = false
        ar.resume()
        sendData(SessionStateMessage(hostTimeS: hostNowS(), state: "running", reason: "resumed"))
    }

    private func save(_ chunk: SaveRecordingChunk) {
        do {
            guard let url = try recordings.receive(chunk) else { return }
            let size = (try? FileManager.default.attributesOfItem(atPath: url.path)[.size] as? Int) ?? chunk.totalBytes
            send(RecordingSavedMessage(name: chunk.name, sizeBytes: size))
            let sheet = UIActivityViewController(activityItems: [url], applicationActivities: nil)
            sheet.popoverPresentationController?.sourceView = view // iPad
            present(sheet, animated: true)
        } catch let error as RecordingError {
            send(ErrorMessage(code: "recording_failed", message: error.message, fatal: false))
        } catch {
            send(ErrorMessage(code: "recording_failed", message: RecordingError.io(error).message, fatal: false))
        }
    }

    private func arFailed(_ error: Error) {
        log.error("ARKit: \(error.localizedDescription, privacy: .public)")
        stopSensors()
        if (error as? ARError)?.code == .cameraUnauthorized {
            send(ErrorMessage(code: "camera_denied", message: "Touvigation cannot use the camera. Please allow camera access for Touvigation in Settings.", fatal: true))
        } else {
            send(ErrorMessage(code: "ar_failed", message: "Camera tracking stopped working. Please close the app and open it again.", fatal: true))
        }
    }

    private func reportBadMessage(_ error: Error) {
        log.error("page message not understood: \(String(describing: error), privacy: .public)")
        // At most once a second: a broken page build must not flood itself with errors.
        let now = hostNowS()
        guard now - lastBadMessageReport_s >= 1 else { return }
        lastBadMessageReport_s = now
        send(ErrorMessage(code: "bad_message", message: "The iPhone app did not understand a message from the page.", fatal: false))
    }

    /// A message the user must hear and see: an alert, spoken (or announced to VoiceOver).
    private func showBlockingMessage(_ text: String) {
        if UIAccessibility.isVoiceOverRunning {
            UIAccessibility.post(notification: .announcement, argument: text)
        } else {
            speech.speak(SpeakRequest(text: text, language: "en", rate: 1, priority: .urgent, interrupt: true))
        }
        guard presentedViewController == nil else { return }
        let alert = UIAlertController(title: "Touvigation needs an update", message: text, preferredStyle: .alert)
        alert.addAction(UIAlertAction(title: "OK", style: .default))
        present(alert, animated: true)
    }

    private static func logType(_ level: String) -> OSLogType {
        switch level {
        case "debug": return .debug
        case "warning", "error": return .error
        default: return .info
        }
    }

    // MARK: Native -> page

    /// Sensor data: only while a compatible page runs a session.
    private func sendData<M: Encodable>(_ message: M) {
        guard pageCompatible, sessionRunning else { return }
        send(message)
    }

    private func send<M: Encodable>(_ message: M) {
        let json: String
        let literal: String
        do {
            json = String(decoding: try BridgeProtocol.encoder.encode(message), as: UTF8.self)
            // The JSON text travels as a JS string literal that the page parses: nothing in a
            // message (a recognised phrase, a label) can ever run as code.
            literal = String(decoding: try JSONEncoder().encode(json), as: UTF8.self)
        } catch {
            log.error("a message could not be encoded: \(error.localizedDescription, privacy: .public)")
            return
        }
        webView.evaluateJavaScript("window.touvigationBridge && window.touvigationBridge.receive(\(literal))", completionHandler: nil)
    }

    // MARK: WKNavigationDelegate

    func webView(_ webView: WKWebView, decidePolicyFor navigationAction: WKNavigationAction, decisionHandler: @escaping (WKNavigationActionPolicy) -> Void) {
        guard let url = navigationAction.request.url else { return decisionHandler(.cancel) }
        if url.scheme == BridgeProtocol.appScheme || url.scheme == BridgeProtocol.depthScheme {
            decisionHandler(.allow)
        } else {
            // Links out (documentation, licences) open in Safari, never inside the shell.
            if navigationAction.targetFrame?.isMainFrame ?? true { UIApplication.shared.open(url) }
            decisionHandler(.cancel)
        }
    }

    func webViewWebContentProcessDidTerminate(_ webView: WKWebView) {
        // The page (and the engine in it) is gone: stop the sensors and start it again.
        stopSensors()
        pageCompatible = false
        webView.reload()
    }
}

/// Forwards script messages without WKUserContentController keeping the controller alive.
final class WeakMessageHandler: NSObject, WKScriptMessageHandler {
    private weak var target: WKScriptMessageHandler?

    init(_ target: WKScriptMessageHandler) {
        self.target = target
    }

    func userContentController(_ controller: WKUserContentController, didReceive message: WKScriptMessage) {
        target?.userContentController(controller, didReceive: message)
    }
}
