// The native side of the page <-> host protocol (docs/bridge.md, protocol version 1).
// Swift names are camelCase; the wire names are snake_case (the encoder and decoder convert),
// so `hostTimeS` travels as `host_time_s` and `worldFromCamera` as `world_from_camera`.

import Foundation

enum BridgeProtocol {
    /// Bump on any change an older page would misread (docs/bridge.md "Versioning").
    static let version = 1
    /// `window.webkit.messageHandlers.touvigation`.
    static let handlerName = "touvigation"
    /// Depth payloads: `touvigation-depth://frame/<seq>`.
    static let depthScheme = "touvigation-depth"
    /// The bundled page: `touvigation-app://app/index.html` (see WebViewController for why not file://).
    static let appScheme = "touvigation-app"
    static let appURL = URL(string: "touvigation-app://app/index.html")!

    static func depthURL(seq: Int) -> String { "\(depthScheme)://frame/\(seq)" }

    /// Said and shown when the page and the app disagree; the page shows the same sentence.
    static let mismatchMessage = "This version of the Touvigation page does not match the Touvigation iPhone app, so guidance cannot start. Please update the app."

    enum VersionCheck: Equatable {
        case compatible
        case mismatch(page: Int, host: Int)
    }

    static func check(pageVersion: Int) -> VersionCheck {
        pageVersion == version ? .compatible : .mismatch(page: pageVersion, host: version)
    }

    static let encoder: JSONEncoder = {
        let e = JSONEncoder()
        e.keyEncodingStrategy = .convertToSnakeCase
        return e
    }()

    static let decoder: JSONDecoder = {
        let d = JSONDecoder()
        d.keyDecodingStrategy = .convertFromSnakeCase
        return d
    }()
}

/// The host clock of every message: seconds since boot, the clock of `ARFrame.timestamp`.
func hostNowS() -> TimeInterval { ProcessInfo.processInfo.systemUptime }

// MARK: - Native -> page

struct Capabilities: Encodable {
    var depthUrl = true
    var base64 = true
    var detector = false
    var handPose = true
    var pedometer = false
    var speechRecognition = false
    var speechSynthesis = true
    var haptics = true
}

struct HelloMessage: Encodable {
    let type = "hello"
    let protocolVersion = BridgeProtocol.version
    let host = "touvigation-ios"
    let hostVersion: String
    let hostTimeS: Double
    let capabilities: Capabilities
    /// While VoiceOver runs, `speak` becomes VoiceOver announcements (the page then keeps
    /// guidance out of its live regions, so nothing is read twice).
    let voiceoverRunning: Bool
}

struct AccessibilityMessage: Encodable {
    let type = "accessibility"
    let voiceoverRunning: Bool
}

struct PoseMessage: Encodable {
    /// ARKit world, metres.
    let positionM: [Float]
    /// Unit quaternion [x, y, z, w] of ARCamera.transform's rotation.
    let orientationXyzw: [Float]
}

struct IntrinsicsMessage: Encodable {
    let fx: Float
    let fy: Float
    let cx: Float
    let cy: Float
    let widthPx: Int
    let heightPx: Int
}

enum DepthFormat: String, Codable {
    case float32
    case uint16Mm = "uint16_mm"
}

struct DepthMessage: Encodable {
    let widthPx: Int
    let heightPx: Int
    let format: DepthFormat
    /// URL path: the payload holds confidence after depth.
    var confidence: Bool?
    var url: String?
    var depthBase64: String?
    var confidenceBase64: String?
}

struct FrameMessage: Encodable {
    let type = "frame"
    let seq: Int
    let hostTimeS: Double
    let timestampS: Double
    let worldFromCamera: PoseMessage
    let intrinsics: IntrinsicsMessage
    let tracking: String
    var depth: DepthMessage?
}

struct DetectionItem: Encodable {
    let label: String
    let score: Float
    /// [x_min, y_min, x_max, y_max], normalised, origin top-left.
    let boxNorm: [Float]
}

struct DetectionsMessage: Encodable {
    let type = "detections"
    let hostTimeS: Double
    let frameTimestampS: Double
    let items: [DetectionItem]
}

struct HandJointMessage: Encodable {
    /// Vision's raw joint key, e.g. `VNHLKITIP`.
    let name: String
    /// Normalised 0..1, origin bottom-left (Vision's convention).
    let x: Float
    let y: Float
    let confidence: Float
}

struct HandPoseMessage: Encodable {
    let type = "hand_pose"
    let hostTimeS: Double
    let frameTimestampS: Double
    let chirality: String?
    let origin = "bottom_left"
    let joints: [HandJointMessage]
}

struct StepsMessage: Encodable {
    let type = "steps"
    let hostTimeS: Double
    let cumulative: Int
}

struct SpeechResultMessage: Encodable {
    let type = "speech_result"
    let hostTimeS: Double
    let text: String
    let final: Bool
    let language: String
    var confidence: Float?
}

enum RecognitionState: String, Encodable {
    case idle, listening, unavailable
    case notAuthorized = "not_authorized"
}

struct SpeechStateMessage: Encodable {
    let type = "speech_state"
    let hostTimeS: Double
    let recognition: RecognitionState
    let speaking: Bool
    var language: String?
    var reason: String?
}

struct SessionStateMessage: Encodable {
    let type = "session_state"
    let hostTimeS: Double
    /// running, paused, stopped
    let state: String
    /// started, resumed, screen_locked, backgrounded, ar_interrupted, requested, ended
    let reason: String
}

struct ErrorMessage: Encodable {
    let type = "error"
    let code: String
    /// A plain sentence a screen reader can read.
    let message: String
    let fatal: Bool
    var hostTimeS: Double? = hostNowS()
}

struct RecordingSavedMessage: Encodable {
    let type = "recording_saved"
    let name: String
    let sizeBytes: Int
}

// MARK: - Page -> native

struct PageHello: Decodable {
    let protocolVersion: Int
    let appVersion: String?
}

struct SessionRequest: Decodable {
    enum Action: String, Decodable { case start, pause, resume, stop }
    let action: Action
}

struct SpeakRequest: Decodable {
    enum Priority: String, Decodable { case info, guidance, warning, urgent }
    let text: String
    let language: String
    /// The engine's speech_rate: 1 is normal, 0.25...4.
    let rate: Double
    let priority: Priority
    let interrupt: Bool
}

enum HapticPattern: String, Decodable { case tick, success, warning }

struct HapticRequest: Decodable {
    let pattern: HapticPattern
}

struct RecognitionRequest: Decodable {
    let language: String
}

struct DepthTransportRequest: Decodable {
    enum Transport: String, Decodable { case url, base64 }
    let transport: Transport
    let format: DepthFormat
}

struct SaveRecordingChunk: Decodable {
    let name: String
    let index: Int
    let count: Int
    let totalBytes: Int
    let base64: String
    let last: Bool
}

struct LogRequest: Decodable {
    let level: String
    let message: String
}

struct PageError: Decodable {
    let code: String
    let message: String
    let protocolVersion: Int?
    let hostProtocolVersion: Int?
    let count: Int?
}

enum PageMessage {
    case hello(PageHello)
    case session(SessionRequest)
    case speak(SpeakRequest)
    case stopSpeaking
    case haptic(HapticRequest)
    case startRecognition(RecognitionRequest)
    case stopRecognition
    case depthTransport(DepthTransportRequest)
    case saveRecording(SaveRecordingChunk)
    case log(LogRequest)
    case error(PageError)

    enum DecodeError: Error, CustomStringConvertible {
        case notAnObject
        case unknownType(String)
        case badFields(type: String, underlying: Error)

        var description: String {
            switch self {
            case .notAnObject: return "the message is not an object with a type"
            case .unknownType(let t): return "unknown message type \(t)"
            case .badFields(let t, let e): return "bad \(t) message: \(e)"
            }
        }
    }

    private struct Envelope: Decodable { let type: String }

    /// `WKScriptMessage.body` (an NSDictionary of JSON values) to a typed message.
    static func decode(_ body: Any) throws -> PageMessage {
        guard JSONSerialization.isValidJSONObject(body),
              let data = try? JSONSerialization.data(withJSONObject: body),
              let envelope = try? BridgeProtocol.decoder.decode(Envelope.self, from: data)
        else { throw DecodeError.notAnObject }
        func fields<T: Decodable>(_ type: T.Type) throws -> T {
            do { return try BridgeProtocol.decoder.decode(T.self, from: data) }
            catch { throw DecodeError.badFields(type: envelope.type, underlying: error) }
        }
        switch envelope.type {
        case "hello": return .hello(try fields(PageHello.self))
        case "session": return .session(try fields(SessionRequest.self))
        case "speak": return .speak(try fields(SpeakRequest.self))
        case "stop_speaking": return .stopSpeaking
        case "haptic": return .haptic(try fields(HapticRequest.self))
        case "start_recognition": return .startRecognition(try fields(RecognitionRequest.self))
        case "stop_recognition": return .stopRecognition
        case "depth_transport": return .depthTransport(try fields(DepthTransportRequest.self))
        case "save_recording": return .saveRecording(try fields(SaveRecordingChunk.self))
        case "log": return .log(try fields(LogRequest.self))
        case "error": return .error(try fields(PageError.self))
        default: throw DecodeError.unknownType(envelope.type)
        }
    }
}
