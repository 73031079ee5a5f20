// Voice in and out (docs/bridge.md "speak", "start_recognition", "speech_result").
// Out: AVSpeechSynthesizer with a voice for the language, or a VoiceOver announcement when
// VoiceOver runs (the two would talk over each other). In: SFSpeechRecognizer (en-US / zh-CN)
// streaming partial and final results; a WKWebView has no usable SpeechRecognition of its own.

import AVFoundation
import Speech
import UIKit

final class SpeechIO: NSObject, AVSpeechSynthesizerDelegate {
    /// Delivered on the main queue.
    var onResult: ((SpeechResultMessage) -> Void)?
    var onState: ((SpeechStateMessage) -> Void)?

    private let synthesizer = AVSpeechSynthesizer()
    private let audioEngine = AVAudioEngine()
    private var recognitionRequest: SFSpeechAudioBufferRecognitionRequest?
    private var recognitionTask: SFSpeechRecognitionTask?
    private var recognitionLanguage: String?
    private var recognition: RecognitionState = .idle
    /// Utterances handed to the synthesiser and not yet finished (it queues them itself and
    /// offers no count). Stopping drops them all, so the set is cleared there.
    private var inFlight = Set<ObjectIdentifier>()
    /// Each recognition run's number: a finished earlier run must not stop a newer one.
    private var generation = 0

    override init() {
        super.init()
        synthesizer.delegate = self
    }

    static func locale(for language: String) -> String {
        language == "zh" ? "zh-CN" : "en-US"
    }

    /// One audio session for both directions, set once: speech must stay audible while listening.
    static func configureAudioSession() throws {
        let session = AVAudioSession.sharedInstance()
        try session.setCategory(.playAndRecord, mode: .default, options: [.defaultToSpeaker, .allowBluetooth, .duckOthers])
        try session.setActive(true)
    }

    // MARK: Synthesis

    func speak(_ request: SpeakRequest) {
        if UIAccessibility.isVoiceOverRunning {
            // VoiceOver owns speech; announcing through it keeps one voice and the user's settings.
            UIAccessibility.post(notification: .announcement, argument: request.text)
            return
        }
        let important = request.priority == .warning || request.priority == .urgent
        if request.interrupt {
            stop(at: .immediate)
        } else if inFlight.count >= 2 {
            // One speaking and one waiting is enough (the engine paces speech; a backlog would
            // say stale directions). A newer important message replaces what waits.
            guard important else { return }
            stop(at: .word)
        }
        let utterance = AVSpeechUtterance(string: request.text)
        utterance.voice = AVSpeechSynthesisVoice(language: SpeechIO.locale(for: request.language))
        utterance.rate = SpeechIO.synthesizerRate(request.rate)
        inFlight.insert(ObjectIdentifier(utterance))
        synthesizer.speak(utterance)
        sendState()
    }

    func stopSpeaking() {
        stop(at: .immediate)
        sendState()
    }

    private func stop(at boundary: AVSpeechBoundary) {
        synthesizer.stopSpeaking(at: boundary)
        inFlight.removeAll()
    }

    /// The engine's rate (1 normal, 0.25...4, doubling per step) onto AVSpeechUtterance's 0...1
    /// scale, whose default (0.5) is normal speech: two doublings reach either end.
    static func synthesizerRate(_ rate: Double) -> Float {
        let octaves = Float(log2(min(4, max(0.25, rate)))) / 2 // -1...1
        let normal = AVSpeechUtteranceDefaultSpeechRate
        let r = octaves >= 0
            ? normal + (AVSpeechUtteranceMaximumSpeechRate - normal) * octaves
            : normal + (normal - AVSpeechUtteranceMinimumSpeechRate) * octaves
        return min(AVSpeechUtteranceMaximumSpeechRate, max(AVSpeechUtteranceMinimumSpeechRate, r))
    }

    func speechSynthesizer(_ synthesizer: AVSpeechSynthesizer, didFinish utterance: AVSpeechUtterance) {
        inFlight.remove(ObjectIdentifier(utterance))
        sendState()
    }

    func speechSynthesizer(_ synthesizer: AVSpeechSynthesizer, didCancel utterance: AVSpeechUtterance) {
        inFlight.remove(ObjectIdentifier(utterance))
        sendState()
    }

    // MARK: Recognition

    func startRecognition(language: String) {
        stopRecognition()
        SFSpeechRecognizer.requestAuthorization { [weak self] status in
            DispatchQueue.main.async {
                guard let self else { return }
                guard status == .authorized else {
                    self.setRecognition(.notAuthorized, language: language, reason: "Speech recognition is turned off for Touvigation in Settings, so use the buttons or type instead.")
                    return
                }
                AVAudioApplication.requestRecordPermission { granted in
                    DispatchQueue.main.async {
                        if granted {
                            self.beginRecognition(language: language)
                        } else {
                            self.setRecognition(.notAuthorized, language: language, reason: "The microphone is turned off for Touvigation in Settings, so use the buttons or type instead.")
                        }
                    }
                }
            }
        }
    }

    func stopRecognition() {
        guard recognitionRequest != nil || recognitionTask != nil else { return }
        // endAudio lets the recogniser deliver its last final result before the task ends.
        recognitionRequest?.endAudio()
        if audioEngine.isRunning {
            audioEngine.stop()
            audioEngine.inputNode.removeTap(onBus: 0)
        }
        recognitionRequest = nil
        setRecognition(.idle, language: recognitionLanguage, reason: nil)
    }

    private func beginRecognition(language: String) {
        guard let recognizer = SFSpeechRecognizer(locale: Locale(identifier: SpeechIO.locale(for: language))), recognizer.isAvailable else {
            setRecognition(.unavailable, language: language, reason: "Speech recognition is not available for this language right now.")
            return
        }
        let request = SFSpeechAudioBufferRecognitionRequest()
        request.shouldReportPartialResults = true
        // On the device when it can: commands work offline and no audio leaves the phone.
        if recognizer.supportsOnDeviceRecognition { request.requiresOnDeviceRecognition = true }

        let input = audioEngine.inputNode
        let format = input.outputFormat(forBus: 0)
        input.installTap(onBus: 0, bufferSize: 1024, format: format) { buffer, _ in
            request.append(buffer)
        }
        audioEngine.prepare()
        do {
            try audioEngine.start()
        } catch {
            input.removeTap(onBus: 0)
            setRecognition(.unavailable, language: language, reason: "The microphone could not be started.")
            return
        }
        recognitionRequest = request
        recognitionLanguage = language
        generation += 1
        let run = generation
        recognitionTask = recognizer.recognitionTask(with: request) { [weak self] result, error in
            let now = hostNowS()
            DispatchQueue.main.async {
                guard let self else { return }
                if let result {
                    let text = result.bestTranscription.formattedString
                    var message = SpeechResultMessage(hostTimeS: now, text: text, final: result.isFinal, language: language)
                    if result.isFinal {
                        let segments = result.bestTranscription.segments
                        if !segments.isEmpty { message.confidence = segments.map(\.confidence).reduce(0, +) / Float(segments.count) }
                    }
                    self.onResult?(message)
                }
                // A result is what the user said, even from an earlier run; ending is per run.
                if run == self.generation, error != nil || result?.isFinal == true {
                    self.recognitionTask = nil
                    self.stopRecognition()
                }
            }
        }
        setRecognition(.listening, language: language, reason: nil)
    }

    private func setRecognition(_ state: RecognitionState, language: String?, reason: String?) {
        recognition = state
        sendState(language: language, reason: reason)
    }

    private func sendState(language: String? = nil, reason: String? = nil) {
        onState?(SpeechStateMessage(hostTimeS: hostNowS(), recognition: recognition, speaking: synthesizer.isSpeaking || !inFlight.isEmpty, language: language, reason: reason))
    }
}
